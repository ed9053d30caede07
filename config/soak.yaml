# `parkact soak`: P <-> not-P cycles in lockstep, the spring loaded once at the start.
first_request_s: 0.4          # after spring loading (~0.16 s)
half_cycle_s: 0.3             # a request every this long: the shift (0.10-0.17 s) and a dwell
warmup_cycles: 5              # memory is measured from here (imports, DDS buffers settle first)
truth_every_n: 10             # the plant's ground truth at 100 Hz: the driver only needs progress
