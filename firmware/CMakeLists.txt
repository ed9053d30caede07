# The rig MCU's side of the protocol, portable C99 (docs/rig-protocol.md). Built here as a
# static library (for an MCU port), a shared one (the host's MCU emulator loads it with
# ctypes) and its unit tests:
#   cmake -S firmware -B build/firmware && cmake --build build/firmware && ctest --test-dir build/firmware
cmake_minimum_required(VERSION 3.16)
project(parkact_fw C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  add_compile_options(-Wall -Wextra -Wpedantic -Wconversion -Werror)
endif()

set(FW_SOURCES src/codec.c src/mcu.c)
add_library(parkact_fw STATIC ${FW_SOURCES})
target_include_directories(parkact_fw PUBLIC include)
add_library(parkact_fw_shared SHARED ${FW_SOURCES})
target_include_directories(parkact_fw_shared PUBLIC include)
set_target_properties(parkact_fw_shared PROPERTIES OUTPUT_NAME parkact_fw)

enable_testing()
add_executable(test_fw test/test_fw.c)
target_link_libraries(test_fw parkact_fw)
add_test(NAME firmware COMMAND test_fw ${CMAKE_CURRENT_SOURCE_DIR}/test/vectors.txt)
