# State of the actuator as the controller and its supervisor see it.
uint8 STATE_BOOT=0
uint8 STATE_SPRING_LOADING=1
uint8 STATE_READY=2
uint8 STATE_SHIFTING=3
uint8 STATE_FAULT=4
uint8 STATE_EMERGENCY=5

# fault bit flags (latched until /parkact/controller/reset)
uint32 FAULT_OVERCURRENT=1
uint32 FAULT_STALL=2
uint32 FAULT_POSITION_SENSOR=4
uint32 FAULT_CURRENT_SENSOR=8
uint32 FAULT_MEASUREMENT_TIMEOUT=16
uint32 FAULT_SHIFT_TIMEOUT=32
uint32 FAULT_POWER_LOSS=64
# I2t thermal estimate of the motor winding above its limit
uint32 FAULT_OVERTEMPERATURE=128
# spring loading did not latch within its timeout
uint32 FAULT_SPRING_LOAD_TIMEOUT=256
# no armature current under a full command with the supply present: motor or bridge open/shorted
uint32 FAULT_DRIVE_CIRCUIT=512
# the supply below what the bridge drives at while a move out of P ran on, unbraked: the latch
# released, the spring returns the cable to P (EMERGENCY)
uint32 FAULT_UNDERVOLTAGE=1024

std_msgs/Header header
uint8 state
# gear the measured position says (GearRequest constants), or GEAR_UNKNOWN
uint8 gear
uint8 target_gear
bool spring_loaded
uint32 faults
string message
# m, drive-runner position as measured
float64 position
# m, position target of the running movement
float64 target_position
# V, last commanded armature voltage
float64 voltage
# gear commands received and waiting for their time (scheduled requests)
uint32 pending_requests
# when the controller entered `state` (its clock, as header.stamp): a status read after others
# were lost (a starved subscriber) still dates its state
builtin_interfaces/Time state_since
