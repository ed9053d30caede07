# The CAN bridge (ros2 run parkact_selector can_bridge): shifter and vehicle frames in,
# the actuator's status out, as config/can/parkact.dbc defines them (cycle times, E2E data ids).
can_bridge:
  ros__parameters:
    # python-can interface: socketcan (a real or vcan bus), udp_multicast (a bus between
    # processes on this machine without vcan), virtual (within one process)
    interface: udp_multicast
    channel: 239.74.163.2          # socketcan: can0 / vcan0; udp_multicast: a multicast group
    port: 43113                    # udp_multicast only
    dbc: ""                        # "": config/can/parkact.dbc
    stale_cycles: 3                # a frame older than this many of its cycles is stale
    request_repeat_s: 0.5          # a held lever's request asked again while the actuator is elsewhere
    # the bus socket's receive buffer (SO_RCVBUF; the kernel caps it at net.core.rmem_max, 4 MiB
    # here): the default 208 KiB held ~270 frames, and a descheduled reader lost the rest of a burst
    receive_buffer_bytes: 4194304
    diagnostics_period_s: 1.0
    # a refused frame is logged at most this often (each is counted on /diagnostics): a bridge
    # that logged every late frame of a backlog spent more time logging than the frames took
    refusal_log_period_s: 1.0
    # SCHED_FIFO for the bridge's threads where permitted (0: never), below a real-time plant's
    # (50) and controller's (45): at normal priority, beside a real-time stack and a lockstep one,
    # its frames waited 30-380 ms in the receive buffer, three cycles being the stale limit
    fifo_priority: 40
