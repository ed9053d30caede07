# The scenario runner (parkact sim, parkact up's scenarios, the tests): how a run starts.
scenario_runner:
  # A wall-clock run (a rig, --realtime): the gear requests go out stamped this long before
  # the plant is activated at t = 0, so the selector schedules each and the (real-time)
  # controller takes it on its stamp. Sent once the plant ran, a runner starved on a busy
  # 2-core host sent them 2.5 s late, all at once: P, not-P and P again within 40 ms.
  wall_clock_start_lead_s: 1.0

# The launcher (parkact up, sim, demo, bench, the tests' stacks): one stack to a ROS domain.
launcher:
  # Bring-up waits at most this long for the graph to list the nodes it started, then refuses
  # if it lists a second node of one of their names: another stack on the same domain (a
  # parkact up, a ros2 run) would cross samples and commands with this one. (A bench beside a
  # running stack configured that stack's controller instead of its own: "configure failed".)
  graph_wait_s: 2.0
  # A node whose process died without leaving the graph (SIGKILL, a crash) stays listed until
  # its DDS participant's lease runs out: Fast DDS's default, 20 s (measured: 19.9 s). A stack
  # that this process killed a node of is not taken for another stack for that long.
  dds_lease_s: 20.0
