# `parkact soak`: P <-> not-P cycles in lockstep, the spring loaded once at the start.
first_request_s: 0.4          # after spring loading (~0.16 s)
half_cycle_s: 0.3             # a request every this long: the shift (0.10-0.17 s) and a dwell
warmup_cycles: 5              # memory is measured from here (imports, DDS buffers settle first)
truth_every_n: 10             # the plant's ground truth at 100 Hz: the driver only needs progress
interactive:                  # `parkact soak --interactive`: the default stack while CLI-like processes come and go
  shift_every_s: 1.0          # a Shift goal every this long (actuator time), alternating not-P and P
  churn_every_s: 1.0          # a new rclpy process (list / echo / call / param, in turn) this often
  busy_processes: 2           # spinning processes beside the stack (one under SCHED_FIFO where permitted)
  busy_fifo_priority: 1       # the lowest real-time priority: above every normal process, below a real-time plant's
  shift_max_s: 0.25           # spec: request to READY in the gear (lockstep shifts take 0.10-0.17 s)
  final_error_max_m: 50.0e-6  # spec: drive runner within this of its target at the end
  goal_timeout_s: 30.0        # wall time a Shift goal may take before the soak calls it lost (a starved machine is slow)
