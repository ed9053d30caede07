# The scenario runner (parkact sim, parkact up's scenarios, the tests): how a run starts.
scenario_runner:
  # A wall-clock run (a rig, --realtime): the gear requests go out stamped this long before
  # the plant is activated at t = 0, so the selector schedules each and the (real-time)
  # controller takes it on its stamp. Sent once the plant ran, a runner starved on a busy
  # 2-core host sent them 2.5 s late, all at once: P, not-P and P again within 40 ms.
  wall_clock_start_lead_s: 1.0
