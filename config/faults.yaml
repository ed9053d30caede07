# The fault x phase matrix (`parkact faults`): when each fault strikes, and what the
# required outcome allows. A park lock must fail to P, never to motion.
phases:                       # gear requests before the fault, then the fault at t_fault_s (sim time)
  spring_loading:   {requests: [], t_fault_s: 0.05}
  ready_p:          {requests: [], t_fault_s: 0.35}
  shift_p_to_not_p: {requests: [[0.40, notP]], t_fault_s: 0.45}
  ready_not_p:      {requests: [[0.40, notP]], t_fault_s: 0.75}
  shift_not_p_to_p: {requests: [[0.40, notP], [0.80, P]], t_fault_s: 0.83}
horizon_s: 0.6                # simulated after the fault
power_restore_after_s: 0.1    # power_restore: the supply returns this long after the loss
double_fault_after_s: 0.02    # stuck_sensor_then_power_loss: the supply lost this long after the pot sticks
sensor_periods: 5             # a sensor fault: motor off within this many control periods
at_p_m: 0.1e-3                # "the cable at P": within this of P
# once the motor is no longer driven, the runner stops on the braking bridge within this
# distance: short-circuit braking from the speed 12 V gives it in 60 ms (0.12-0.19 m/s over
# the three motor sets) takes 2.6-4.4 mm (test_braking_distance_bounds_the_matrix_allowance)
stopping_distance_m: 5.0e-3
selector_request_after_s: 0.3 # selector_killed: a request handed over earlier, due this long after the kill
stack:                        # the stack rows (lockstep over DDS)
  # controller_killed: the plant steps on every this much wall time without commands (the other
  # rows keep the plant's own node.lockstep_idle_s: it waits for a slow controller, as lockstep must)
  lockstep_idle_s: 0.05
  wall_timeout_s: 60.0        # one row
can:                          # the CAN rows (the requests as frames through can_bridge, paced at real time)
  babble_frames: 300          # can_shifter_babbling: spoiled frames (another gear, a bad CRC), one a millisecond
  lever_after_s: 0.05         # can_bus_silent: the lever moved to the other gear this long into the silence
  # can_bus_silent mid-shift: the silence strikes once the controller has taken the shift on (the
  # lever's frames reach it in wall time), at t_fault_s or later, waiting at most this much sim time
  accept_wait_s: 0.3
  # of the spoiled frames sent, the bridge must count at least this share as refused: python-can's
  # udp_multicast (no vcan here) drops datagrams while the bridge's reader is descheduled (265 of
  # 300 arrived once, with two rows side by side); what must not happen is any motion
  babble_counted_min: 0.8
  count_wait_s: 3.0           # after the run, at most this long for the bridge's count to come in ...
  diagnostics_period_s: 0.1   # ... which it publishes this often in these rows
  port_base: 43300            # each row's udp_multicast port: this + its ROS_DOMAIN_ID % 200
