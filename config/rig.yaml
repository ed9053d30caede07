# The real plant: the rig node (ros2 run parkact_plant rig) and the MCU emulator that stands in
# for the rig without hardware. Protocol: docs/rig-protocol.md. Sources: the thesis's rig (4.2,
# 4.3; ../shared/spec/model.md section 4); "assumed" where it names no number.
rig:
  ros__parameters:
    port: /tmp/parkact-rig          # a serial device (/dev/ttyACM0) or the emulator's pty link
    baud: 921600                    # UART; the 1 kHz sample stream needs 27 % of it (docs/rig-protocol.md)
    handshake_timeout_s: 1.0        # HELLO -> HELLO_ACK, CONFIG -> CONFIG_ACK
    link_timeout_s: 0.05            # no sample this long: the link is down (reported; the controller's own watchdog acts)
    reconnect_period_s: 0.5         # a lost port is reopened and the MCU reconfigured this often
    # the MCU's command watchdog: the simulated plant's rule and numbers (plant.yaml node.*)
    watchdog_ms: 20
    brake_ms: 100
    pwm_frequency_hz: 10000         # BTS7960 (4.3.1)
    duty_limit: 0.98                # |duty| at most (the bridge's bootstrap needs off-time), assumed
    realtime_fifo_priority: 50      # the serial reader thread under SCHED_FIFO where permitted (0: never)
    autostart: true                 # configure + activate itself (ros2 run); a launcher sets false
    diagnostics_period_s: 1.0
    # /parkact/rig/state every n-th sample, and at once on any change of the bridge, the
    # watchdog flag, the faults or the latch (each sample's values are on position, current and
    # supply). Every sample (n = 1) was a fourth of the node's publishing and a fifth of a
    # recorder's load on a 2-core host already short of CPU with the emulator beside it
    state_every_n: 10
    # at its stop, the writers wait at most this long for their readers (a recorder behind)
    # to acknowledge what was sent, before they go (ManagedNode.flush_writers)
    stop_flush_s: 2.0
    calibration:                    # raw counts -> SI (parkact rig calibrate records the pot's two points)
      adc_bits: 12                  # must match the MCU's HELLO_ACK
      pot:                          # two-point: counts at two known drive-runner positions
        low_counts: 0               # defaults: plant.yaml's pot (zero offset -1 mm, 30 mm stroke)
        low_position_m: -1.0e-3
        high_counts: 4095
        high_position_m: 29.0e-3
      current:                      # ACS712ELC-20A through the 12-bit ADC
        zero_v: 2.5
        sensitivity_v_per_a: 0.100
        adc_reference_v: 5.0
      supply:                       # resistive divider into the ADC (plant.yaml supply_sensor)
        divider_ratio: 0.25
        adc_reference_v: 5.0
mcu_emulator:
  ros__parameters:
    pty: /tmp/parkact-rig           # the symlink to the pty's device the rig node opens
    baud: 921600                    # for the link budget (a pty itself has no rate)
    corrupt_rate: 0.0               # per byte, each way
    drop_rate: 0.0                  # per frame, MCU to host
    latency_s: 0.0
    fifo_priority: 60               # the MCU's tick under SCHED_FIFO, above the host's loop (50): a board never waits for the host
    seed: 1
