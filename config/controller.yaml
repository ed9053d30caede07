# Position controller, sequencer and safety supervisor (thesis ch. 6; model.md section 6).
# ROS 2 parameter file for the controller node; the control core reads the same file.
controller:
  ros__parameters:
    control_period_s: 1.0e-3        # 1 kHz (the thesis ran the PI at 1/f_pwm)
    node:
      # wall-clock watchdog on the measurements (plant gone, link down). In lockstep the plant
      # paces the run and may rightly send nothing for a while: it re-sends every
      # node.lockstep_idle_s (1 s) while its controller is silent, and a recorder that lags holds
      # it up to node.recorder_give_up_s (5 s). At 1 s (= the idle re-send) a controller just
      # reactivated latched MEASUREMENT_TIMEOUT in 1 of 3 fresh-clone suites and beside a
      # real-time stack: 6 s, beyond both. Against a plant on the wall
      # clock (real time, a rig: told by the measurements' stamps, whoever started the nodes)
      # realtime_measurement_stale_wall_s: 50 sensor periods (rclpy processes on a busy 2-core
      # machine see 20 ms scheduling gaps now and then)
      measurement_stale_wall_s: 6.0
      realtime_measurement_stale_wall_s: 0.05
      # against a wall-clock plant, spring loading (above the current rating for ~0.15 s) starts
      # only once the measurements have come this long with no gap over 3 periods: a process
      # that has just started answers its first samples late, the plant's watchdog braked the
      # runner mid-loading, and the longer loading latched an overcurrent
      realtime_boot_settle_s: 0.2
      # ... a gap: more than this between two measurements' arrivals. 10 ms: half the plant's
      # watchdog, and above this busy 2-core machine's ordinary scheduling noise (with 3 ms, on
      # an hour when the loop without ROS missed 1-5 % of its periods, a rig run stayed in
      # BOOT for 2 s of its 2.8 s scenario); a start-up stall is tens to hundreds of ms
      realtime_boot_max_gap_s: 0.01
      # against a wall-clock plant a command reaches the bridge up to the plant's command watchdog
      # late (config/plant.yaml command_timeout_s, config/rig.yaml watchdog_ms) without its samples
      # saying so (later, they do: Current.watchdog_tripped). The supervisor's no-current rule
      # waits this much beyond its power_loss_time_s, the frozen-pot rule beyond its
      # stuck_settle_s (1 rig run in 6 latched a false "position reading frozen" with the bridge
      # still on an older, weaker command): over the MCU emulator on this busy 2-core
      # machine, a shift's first full command came ~5 ms late now and then, and each time the
      # 4 ms rule latched a false DRIVE_CIRCUIT (out of P, an EMERGENCY). The supply's own
      # measurement still tells a lost supply at once. Lockstep: 0 (the plant waits for it).
      realtime_command_latency_s: 0.02
      # SCHED_FIFO for the whole process where permitted (0: the normal scheduler). Lockstep
      # needs none (the plant waits for every command). Against a wall-clock plant: realtime_fifo_priority,
      # below the plant's loop (50): on a loaded machine a controller at normal priority answered
      # more than the plant's 20 ms watchdog late, the bridge opened under a full-voltage command,
      # and the supervisor took the missing current for a lost supply
      fifo_priority: 0
      realtime_fifo_priority: 45
      # the executor (gear commands, reset, timers) runs this often beside the measurements;
      # each run rebuilds a wait set of every entity, ~0.3 ms here
      housekeeping_s: 0.01
      # a managed node: configure and activate itself once started (ros2 run); a launcher
      # (parkact up, sim) sets false and drives the transitions (/controller/change_state)
      autostart: true
      # the loop's topics: reliable (re-sent after a lost sample or a cut link) | best_effort
      # (KEEP_LAST 1, nothing re-sent); both ends must agree. parkact twohost --loop-qos compares them
      loop_reliability: reliable
      # at its stop, the writers wait at most this long for their readers (a recorder behind)
      # to acknowledge what was sent, before they go (ManagedNode.flush_writers)
      stop_flush_s: 2.0
    supply_voltage_v: 12.0          # output saturation +-supply (6.3)
    # the PI saturates at the measured supply once it reads this far below the nominal (a 9 V
    # cold start): nearer, the sensor's +-20 mV noise would move the saturation every period
    supply_saturation_margin_v: 0.25
    # the gears offered: [P, notP] (the customer gearbox) | [P, R, N, D] (presets/prnd.yaml)
    gears: [P, notP]
    positions:
      p_m: 0.0                      # drive runner == cable while latched (model.md section 2)
      not_p_m: 12.0e-3
      # R, N, D along the extended stroke of presets/prnd.yaml (used when gears names them)
      r_m: 8.0e-3
      n_m: 16.0e-3
      d_m: 24.0e-3
      spring_loaded_m: 0.0          # the latch catches here
      relaxed_m: 15.0e-3            # s_load: where the drive runner rests before loading
    gear_hysteresis:                # gear from the measured position
      p_enter_m: 1.0e-3
      p_leave_m: 2.0e-3
      not_p_enter_m: 11.0e-3
      not_p_leave_m: 10.0e-3
      enter_m: 1.0e-3               # R, N, D: within this of the position: in the gear ...
      leave_m: 2.0e-3               # ... beyond this: left it
    stop:                           # stop condition (6.4)
      tolerance_m: 0.04e-3          # inside the 50 um final-error spec: an 80 um band let overshoot stand
      hold_s: 0.01
      # once in the band, out of it only beyond tolerance + this: the runner's ~40 um overshoot
      # rests at the band's edge, where each ADC count (7.3 um) of noise restarted the hold and
      # spread the shift times over 11 ms (7 %); two counts: 2 ms, final error still <= 43 um
      exit_margin_m: 15.0e-6
      # the hold ends only with the reading at most creep_m further back the way it came than
      # anywhere in the last creep_window_s (two ADC counts: a count of noise passes): a runner
      # rebounding off P's block below the speed estimate's noise, cut at the hold's end,
      # coasted on to 56-60 um (parkact sweep)
      creep_m: 10.0e-6
      creep_window_s: 0.005
      resume_band_m: 0.5e-3
      # at rest the reading left its band more than resume_limit times within resume_window_s:
      # a drifting pot (held to its target, the runner follows the drift away from P), not a
      # runner that moves: FAULT_POSITION_SENSOR
      resume_limit: 2
      resume_window_s: 2.0
      correction_max_s: 0.25        # ... or one correction at rest still going after this (it chases the drift)
    load_profile: customer          # customer | test_gearbox: which shift gains
    gains:                          # kp V/m, ki V/(m s), kd V s/m
      # p_to_not_p: PID from `parkact tune` (both thesis motor sets, conditional anti-windup);
      # its reference accelerates at 20 m/s^2 (as hard as the motor can: the reference waits
      # while the actuator lags) and brakes at 2.3 m/s^2 (the filtered-test set overshoots
      # 2.8 % from 2.8 m/s^2 on). not_p_to_p: from `parkact tune`, its reference speed then raised
      # from 0.1374 to 0.14 m/s: the chosen set at 16 V / -40 degC, bound by the reference there,
      # took 1.253x bang-bang, now 1.240x (every corner within 1.25x: parkact bench control
      # --corners); parkact sweep --samples 400 --corners --seed 1: 39 failures, not 40, one
      # rebound off the P block fewer; 0.143 m/s: a corner out again. (`parkact tune --corners` gave
      # kp 796800, ki 1540, kd 99.9 on a 0.21 m/s, 13.3 / 22.1 m/s^2 reference: 1.02x bang-bang at
      # 16 V / -40 degC, where these took 1.25x, and no rebound of the 5 mH set off the P block;
      # not shipped: it strikes the block at 0.18-0.23 m/s, not 0.12-0.15, and over the rig's MCU,
      # which applies a command a tick late, a runner once rested 66 um from P after a shift.)
      # test_gearbox keeps the symmetric 1.6 m/s^2 reference (its lever load differs).
      # A pure PI on a step overshoots >= 11 %: the D term acts on the measurement.
      spring_loading: {kp: 20000.0, ki: 1000.0, kd: 0.0}   # settling irrelevant: the latch stops it
      p_to_not_p: {kp: 29220.0, ki: 93.48, kd: 168.8, max_speed_m_s: 0.2, max_accel_m_s2: 20.0, max_decel_m_s2: 2.3}
      not_p_to_p: {kp: 178900.0, ki: 12.11, kd: 12.38, max_speed_m_s: 0.14, max_accel_m_s2: 19.83}
      # gear_to_gear: between two gears neither of which is P (presets/prnd.yaml tunes its own);
      # the customer gearbox has none, so it is the out-of-P set
      gear_to_gear: {kp: 29220.0, ki: 93.48, kd: 168.8, max_speed_m_s: 0.2, max_accel_m_s2: 20.0, max_decel_m_s2: 2.3}
      test_gearbox: {kp: 29220.0, ki: 93.48, kd: 168.8, max_speed_m_s: 0.1132, max_accel_m_s2: 1.634}
      # law: pid (the gains above on the reference below) | braking_curve (out of P: the speed
      # command from the distance left and the motor's braking as estimated now, braking_curve
      # below; a fixed reference braked where the weakest motor must: 1.2-1.6 x bang-bang
      # across 9-16 V x -40...85 degC, its hot filtered-set corner not arriving)
    laws: {p_to_not_p: braking_curve}
    braking_curve:                  # laws: braking_curve (braking_curve.py)
      # of the braking the motor can give that the curve counts on, for a winding of no inductance,
      # less margin_drop_per_ms_l_over_r per ms of its L/R as estimated: the chosen set (0.26 ms)
      # 0.92, the 5.2 mH set (4.7 ms at 20 degC) 0.86. One margin of 0.85 for both took the chosen set
      # at 16 V / -40 degC 1.37x bang-bang; 0.9 took the 5.2 mH set there 1.65x (its slow current
      # overshot the curve: parkact bench control --corners)
      margin: 0.92
      margin_drop_per_ms_l_over_r: 0.012
      # J_motor (gear ratio / screw lead)^2 = 7.4e-6 kg m^2 x (3.75 / 8.08e-4 m/rad)^2 (table 5.1, 2.2)
      effective_mass_kg: 159.0
      speed_gain_v_s_per_m: 400.0   # the speed loop: volts per m/s short of or beyond the command
      end_gain_per_s: 100.0         # the last stretch: speed command = this x the distance left
      # before the braking current is there, beyond the winding's L/R: the speed filter's lag
      # (1 ms: the 5.2 mH set at 16 V / -40 degC overshot its curve and took 1.65 x bang-bang)
      delay_s: 2.0e-3
      # a current loop on the estimated L: the 5.2 mH set's current, following the voltage in its
      # L/R (4.7 ms warm, 6 ms cold), braked the runner 0.28 mm short at 16 V / -40 degC (1.27x
      # bang-bang). 6 and 8 ms: every corner row within target; 4, 5 and 7 ms: that row 1.31-1.36x
      # (its end game lands in the band or needs a second approach: parkact bench control --corners)
      current_loop_time_constant_s: 6.0e-3
      # the stop condition's hold starts in its band only this slow: the curve's end-game on the
      # 5.2 mH set crossed the band backwards at 8 mm/s and rolled on 0.2 mm with the motor cut
      stop_max_speed_m_s: 5.0e-3
      # ... and moving away from the target only this slow: the 5 mH set's current, lagging the
      # curve's end game by its 4.7 ms L/R, drove the runner back through the band at 4-6 mm/s,
      # and cut there it coasted on 20-30 um against the loads' friction (parkact sweep: 50-67 um
      # short)
      stop_max_speed_away_m_s: 2.0e-3
      # the armature as it is now (armature_estimate.py), from u = R i + L di/dt + k_e v each driven
      # period; the prior is current_limit's resistance_ohm and back_emf_v_s_per_m
      estimator:
        inductance_h: 1.84e-4       # prior (chosen set, thesis 5.1)
        resistance_sigma_ohm: 0.5   # the prior's spread: the thesis's sets (0.32 ... 1.1 ohm) and copper at -40 ... 85 degC
        inductance_sigma_h: 3.0e-3
        back_emf_sigma_v_s_per_m: 5.0   # kt over -40 ... 85 degC (-0.2 %/K: +-13 %) and its spread; R takes the rest
        # the parameters' random walk per counted period: R may move 5 % in 1000 such periods
        # (a winding warming by 13 K), k_e 2 %, L 0.2 mH
        resistance_walk_ohm: 1.1e-3
        inductance_walk_h: 6.0e-6
        back_emf_walk_v_s_per_m: 0.037
        # the equation's residual: the pot's 7.3 um count over a period is 0.4 V of back-emf
        noise_v: 0.5
        gate_sigma: 3.0             # beyond: clipped (the runner striking the latch pulled k_e to its bound)
        min_current_a: 1.0          # a period with less says too little (the sensor's noise)
        resistance_min_ohm: 0.3
        resistance_max_ohm: 2.0
        inductance_min_h: 0.0
        inductance_max_h: 0.01
        back_emf_min_v_s_per_m: 40.0
        back_emf_max_v_s_per_m: 75.0
    profile:                        # reference generator for shifts (profile.py)
      enabled: true
      max_speed_m_s: 0.15           # default limits where a gain set names none
      max_accel_m_s2: 4.0
      max_lag_m: 1.0e-3             # the reference waits while the actuator lags it by more
    pid:
      anti_windup: conditional      # conditional | back_calculation (with kp*stroke >> supply, back-calculation
                                    # winds the integral the wrong way during saturation: a stall short of target)
      tracking_gain_per_s: 200.0
      integral_limit_v: 6.0
      derivative_filter_s: 1.0e-3
    current_limit:                  # keeps braking/plugging current within the sensor and the motor
      limit_a: 16.0
      resistance_ohm: 0.7           # motor model of the limiter (chosen set, thesis 5.1)
      min_resistance_ohm: 0.32      # a measured current above the limit scales the model R down to this
      recovery_per_s: 2.0           # (datasheet R) at most; the scale recovers at this rate below it
      back_emf_v_s_per_m: 58.33     # kv / tr_tot: armature volts per m/s of the drive runner
      speed_filter_s: 2.0e-3        # low-pass of the speed estimate from the position
    spring_loading:
      timeout_s: 1.0
      latch_tolerance_m: 0.1e-3     # measured position this close to 0: latch expected
      latch_confirm_s: 0.03         # motor off this long, the position must stay
      release_rise_m: 0.5e-3        # rising more than this with the motor off: not latched
      # the drive runner slower than this short of the latch: full voltage, whatever the PI says.
      # The PI gives 3 V at the last 0.16 mm, and a motor with little to spare (9 V, warm: a stall
      # current 1.0-1.2x the latch's need) stalled there against the spring until the loading
      # timed out (parkact sweep); a fast runner still has the PI's taper into the latch (full
      # voltage all the way struck it at up to 28 A)
      full_drive_below_m_s: 0.02
      max_attempts: 2
    supervisor:
      rated_current_a: 8.0          # table 2.1
      overcurrent_time_s: 0.15      # above rating longer than this: FAULT_OVERCURRENT (6.4)
      # ... while spring loading, which draws about the rating for its whole stroke (6.4) and
      # more with a hot motor (kt falls): 0.15 s failed it above 25 degC, 0.4 s 14 of 410 sweep
      # samples that latch in 0.4-0.9 s at 9-10 A (a stall current 1.0-1.2x the latch's). The heat
      # stays bounded by the I2t below: 0.9 s at 10 A is 32 of its 50 A2s
      spring_loading_overcurrent_time_s: 0.9
      continuous_current_a: 8.0     # I2t: heating above this
      # (i^2 - i_cont^2) integrated, A^2 s (assumed: the copper alone, ~30 g at 385 J/(kg K),
      # takes 50 A2s at 0.7 ohm as a ~3 K hot spot before the iron shares it; the winding model
      # below bounds the heat beyond). 40 tripped a spring loading and three shifts at 15-16 V,
      # which reach 40.1-40.2 (parkact sweep). At 12 V back-to-back shifts settle at 30; at 16 V
      # they climb: 5 a quarter second apart trip it (4 at 40)
      i2t_limit_a2s: 50.0
      i2t_cooling_per_s: 0.5        # the estimate relaxes with this rate when below i_cont
      # the winding's temperature, estimated from the measured current with the motor's lumped
      # thermal model (config/plant.yaml thermal: the controller's copy) from the hottest ambient
      # it may sit in: above winding_trip_c, OVERTEMPERATURE (insulation class F is 155 degC)
      thermal_ambient_c: 85.0
      thermal_copper_alpha_per_k: 0.00393
      thermal_resistance_k_per_w: 6.0
      thermal_time_constant_s: 360.0
      winding_trip_c: 145.0
      stall_voltage_v: 6.0          # |command| above this ...
      stall_speed_m_s: 2.0e-3       # ... and the position moving slower than this ...
      stall_time_s: 0.2             # ... for this long: FAULT_STALL
      position_rail_margin_m: 0.05e-3   # within this of the pot's ends: open/shorted wiper
      position_sensor_min_m: -1.0e-3    # pot range (plant: zero_offset_m, + stroke_m)
      position_sensor_max_m: 29.0e-3
      max_speed_m_s: 0.5            # faster than the mechanism can move: implausible
      stuck_voltage_v: 4.0          # driven this hard (a free motor then moves ~9 ADC counts per ms) ...
      stuck_time_s: 0.001           # ... with the reading frozen this long (a turning runner moves ~9
                                    # counts a period: two equal readings are already a verdict; 3 ms
                                    # took 7 periods to cut the motor; no false trip in 2 x 2000
                                    # core shifts on both motor sets) ...
      stuck_settle_s: 0.006         # ... once driven the same way this long (a rig's MCU applies a
                                    # command at its next tick and samples before it: the current
                                    # a moment after a reversal is still the last move's, and
                                    # the runner has not left its count yet. 4 ms: over the MCU
                                    # emulator a shift into P once tripped 8 ms in, a command late
                                    # by a further period or two; the stuck-pot rows of parkact
                                    # faults --core still cut the motor in 1-3 ms, 83 of 85 as before)
      stuck_current_fraction: 0.6   # ... and the current below this fraction of |V|/R (the motor
                                    # turns: back-emf), not stalled against a block: stuck sensor
      stall_model_resistance_ohm: 0.7   # R of that |V|/R (chosen set, thesis 5.1)
      stuck_current_rise_a: 0.05    # a current rising faster than this per period: still the L/R transient
      current_range_a: 20.0         # ACS712-20A: beyond this, the sensor is open/shorted ...
      current_range_time_s: 0.003   # ... for this long (a surge is shorter)
      measurement_timeout_s: 0.01   # watchdog on position/current
      # two successive samples further apart than this (their stamps): a measurement timeout.
      # Shorter gaps are only blind time: I2t integrates no more than measurement_timeout_s of
      # one (a 335 ms stall once counted 13.7 A over the whole gap and latched OVERTEMPERATURE).
      # A real-time stack on this loaded 2-core machine sees start-up gaps over 120 ms
      max_sample_gap_s: 0.25
      shift_timeout_s: 0.6
      # the measured supply below this: supply lost, EMERGENCY at once, motor off from then on
      # (the spring returns the cable to P; a motor driven against it re-engaged the park lock)
      # (4.5 V: just above the holding magnet's 4 V drop-out, so a 6 V cranking dip is ridden through)
      supply_lost_v: 4.5
      # ... below this (the bridge shuts off at 5.5 V) the motor is not driven: a shift waits,
      # its timeout running, and goes on when the supply is back
      supply_min_drive_v: 5.8
      # the bridge open this long (the freewheel current has decayed) and the current still reads
      # above this for current_rest_time_s: the sensor's zero is off (FAULT_CURRENT_SENSOR)
      current_rest_max_a: 0.5
      current_rest_settle_s: 0.02
      current_rest_time_s: 0.01
      power_loss_voltage_v: 6.0     # without a supply measurement: a command above this ...
      power_loss_current_a: 0.15    # ... and |current| below this ...
      power_loss_time_s: 0.004      # ... for this long: supply lost
      release_jump_m: 1.0e-3        # spring loaded, motor off, runner moved this far: released
      fault_brake_s: 0.05           # on a FAULT the bridge shorts the armature this long, then opens:
                                    # a runner cut mid-shift stops in ~2 ms instead of coasting 4-8 mm
                                    # (away from P, shifting to not-P). 0: open at once (coast).
                                    # EMERGENCY always opens at once: the spring must turn the motor back
