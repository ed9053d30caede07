<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS defaults for the parkact processes (tools/setup.sh points
     FASTRTPS_DEFAULT_PROFILES_FILE here unless one is set already).

     A reliable reader delivers in order: a sample lost on the way holds back every later one
     until the writer's next heartbeat makes the reader ask for it again. Fast DDS's default
     heartbeat period is 3 s; the controller's status (20 Hz) then once reached a scenario
     runner 3 s late. 100 ms bounds that repair for every writer. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="parkact_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
