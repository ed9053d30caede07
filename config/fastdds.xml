<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS defaults for the parkact processes (tools/setup.sh points
     FASTRTPS_DEFAULT_PROFILES_FILE here unless one is set already).

     A reliable reader delivers in order: a sample lost on the way holds back every later one
     until the writer's next heartbeat makes the reader ask for it again. Fast DDS's default
     heartbeat period is 3 s; the controller's status (20 Hz) then once reached a scenario
     runner 3 s late. 100 ms bounds that repair for every writer.

     Discovery: a participant announces itself 5 times 100 ms apart, then every 3 s by
     default; one missed announcement held a stack's start-up back by 3 s in every other run
     (1-4.5 s, once 8 s, to be discovered). 10 initial announcements, then one a second: 1.2-1.7 s.
     parkact_ros.fastdds_profile makes UDP-only variants of this file: the localhost discovery
     (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, see parkact_ros.node_main.use_parkact_middleware)
     and the two hosts of parkact_bringup.netns. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="parkact_participant" is_default_profile="true">
    <rtps>
      <!-- The parkact processes speak UDP (parkact_ros.node_main.use_parkact_middleware). A reader's
           socket keeps 208 KiB by default, ~270 datagrams, 40 ms of the loop's seven 1 kHz topics:
           a recorder descheduled longer lost samples in DDS (242 in 20 s of real time once).
           4 MiB (the kernel caps it at net.core.rmem_max) holds about half a second. -->
      <listenSocketBufferSize>4194304</listenSocketBufferSize>
      <sendSocketBufferSize>4194304</sendSocketBufferSize>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>10</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="parkact_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
