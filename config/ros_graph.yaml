# The ROS graph as every parkact process sees it: the launcher's bring-up (parkact up, sim,
# demo, bench, the tests' stacks) and a managed node started by hand (parkact_ros.namesakes).
# One stack to a ROS domain: a second /plant, /controller or /selector listed is another stack.

# A process's nodes are listed by the others within this long (config/fastdds.xml's ten initial
# announcements 100 ms apart: 1.2-1.7 s measured for a stack's start-up): the launcher waits at
# most this long for the graph to list the nodes it started, a node started by hand looks this
# long for a namesake before it configures. (A bench beside a running stack configured that
# stack's controller instead of its own: "configure failed".)
discovery_wait_s: 2.0
# A node whose process died without leaving the graph (SIGKILL, a crash) stays listed until its
# DDS participant's lease runs out: Fast DDS's default, 20 s (measured: 19.9 s). The launcher
# does not count a node its own process killed for that long; a node started by hand waits that
# long for a namesake to leave before it refuses to configure.
dds_lease_s: 20.0
# how often the graph is looked at while waiting
poll_s: 0.05
