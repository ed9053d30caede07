# parkact can-shifter: the virtual shifter and vehicle ECU (its bus defaults are the bridge's,
# config/can_bridge.yaml).
# SCHED_FIFO for its threads where permitted (0: never; --fifo-priority), as an ECU's 10 ms
# cycle is on a car: at normal priority, beside a real-time stack and a lockstep one, its
# vehicle frames stopped for more than three cycles 70 times in 40 s, and the bridge then
# rightly published the vehicle as unknown each time.
fifo_priority: 40
