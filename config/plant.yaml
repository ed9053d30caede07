# Simulated park-actuator plant. ROS 2 parameter file: the plant node reads it with
# `--ros-args --params-file config/plant.yaml`; the physics core reads the same file.
# Sources: ../shared/spec/model.md section 3 and the thesis (table / section in the comment).
# "assumed" marks defaults where the thesis's number lived only in a lost figure.
plant:
  ros__parameters:
    motor:
      resistance_ohm: 0.7          # 5.1 chosen set (datasheet 0.32, filtered test 1.1)
      inductance_h: 1.84e-4        # 5.1 chosen set (filtered test 5.2e-3)
      torque_constant_nm_per_a: 12.6e-3   # table 2.1, kt = kv
      inertia_kg_m2: 7.4e-6        # table 5.1
      viscous_nm_s_per_rad: 1.0e-6 # table 5.1
      no_load_current_a: 0.25      # table 5.1, i0 threshold
    transmission:
      gear_ratio: 3.75             # table 2.2 helical gear
      gear_efficiency: 0.947
      screw_lead_m_per_rad: 8.08e-4  # table 2.2 screw-nut R_sn
      screw_efficiency: 0.56
      drive_runner_min_m: -0.5e-3  # screw end stops (saturation block, 3.2), assumed
      drive_runner_max_m: 28.0e-3
    runners:
      drive_runner_mass_kg: 0.05   # assumed
      cable_runner_mass_kg: 0.10   # assumed, cable runner + cable + gearbox lever
      friction_static_nm: 6.0e-3   # 5.3, drive runner + transmission, at the motor
      friction_dynamic_nm: 2.0e-3  # 5.3
      cable_friction_static_n: 14.8  # assumed: same runner as the drive one (5.3), 6e-3 N m / C
      cable_friction_dynamic_n: 4.9
      stopped_speed_rad_s: 0.5     # 3.3.1 omega hysteresis (< 1 rad/s)
      cable_stopped_speed_m_s: 1.0e-4  # the same hysteresis on the cable runner, assumed
    spring:
      stiffness_n_per_m: 3760.0    # 5.2
      preload_m: 51.3e-3           # 5.2 x0
      loading_stroke_m: 15.0e-3    # s_load, assumed
    latch:
      release_delay_s: 5.0e-3      # assumed
      capture_gap_m: 0.1e-3        # runners this close (delta >= s_load - gap) and powered: latched
      # assumed: a 12 V holding magnet drops out near a third of its rated voltage, so it holds
      # through a 6 V cranking dip and lets go when the supply is really lost
      magnet_dropout_v: 4.0
    cable:
      not_p_position_m: 12.0e-3    # X_shift, assumed
    load:
      gearbox: customer            # customer | test_rn | none | any name under gearboxes
      gearbox_scale: 1.0           # x the table's forces: part spread, wear (parkact identify estimates it)
    gearboxes:
      customer:                    # 3.3.3: F0 -> Fmax over the first half of X_shift, then F0
        type: force_position
        increasing_position_m: [0.0, 6.0e-3, 6.0e-3, 12.0e-3]
        increasing_force_n: [15.0, 60.0, 15.0, 15.0]
        decreasing_position_m: [0.0, 6.0e-3, 6.0e-3, 12.0e-3]   # not-P -> P: same detent, assumed
        decreasing_force_n: [15.0, 60.0, 15.0, 15.0]
      prnd:                        # presets/prnd.yaml: P, R, N, D 8 mm apart on a 24 mm stroke (assumed):
        type: force_position       # the customer detent (F0 -> Fmax over a segment's first half, then F0) per segment
        increasing_position_m: [0.0, 4.0e-3, 4.0e-3, 8.0e-3, 12.0e-3, 12.0e-3, 16.0e-3, 20.0e-3, 20.0e-3, 24.0e-3]
        increasing_force_n: [15.0, 60.0, 15.0, 15.0, 60.0, 15.0, 15.0, 60.0, 15.0, 15.0]
        decreasing_position_m: [0.0, 4.0e-3, 4.0e-3, 8.0e-3, 12.0e-3, 12.0e-3, 16.0e-3, 20.0e-3, 20.0e-3, 24.0e-3]
        decreasing_force_n: [15.0, 60.0, 15.0, 15.0, 60.0, 15.0, 15.0, 60.0, 15.0, 15.0]
      test_rn:                     # 3.3.3 test gearbox, torque vs lever angle, R at 0
        type: torque_angle
        lever_arm_m: 0.05
        increasing_angle_deg: [0.0, 8.0, 8.0, 12.0]     # R -> N: rises over 2/3, back to T0
        increasing_torque_nm: [0.5, 2.0, 0.5, 0.5]
        decreasing_angle_deg: [0.0, 4.0, 12.0]          # N -> R: falls over 2/3, then T0
        decreasing_torque_nm: [0.5, 0.5, 2.0]
    bridge:
      supply_voltage_v: 12.0       # 4.3.3 BTS7960 on the 12 V battery
      pwm_frequency_hz: 10000.0    # 4.3.1
      mode: averaged               # averaged | switching
      switching_substeps_per_period: 20   # thesis: solver 50x finer than 1/f_pwm
      averaged_substep_s: 100.0e-6    # exact ZOH: 1.7 um from solve_ivp over the bench cycle (parkact bench plant)
      diode_drop_v: 0.7            # freewheel body diode, assumed
      undervoltage_v: 5.5          # BTS7960 undervoltage shutdown
      # a command up to this fraction beyond the supply is the full duty, not refused: a
      # controller saturating at its measured supply reads it a sensor's error high (16.03 V of 16 V;
      # the divider's 1 % resistors)
      command_tolerance_frac: 0.02
    position_sensor:               # 4.2.1 Bourns linear pot on the drive runner
      stroke_m: 30.0e-3
      zero_offset_m: -1.0e-3       # drive-runner position at the pot's 0 count, assumed
      adc_bits: 12
      noise_std_m: 3.0e-6          # assumed
    current_sensor:                # 4.2.2 ACS712ELC-20A
      range_a: 20.0
      sensitivity_v_per_a: 0.100
      zero_v: 2.5
      adc_reference_v: 5.0
      adc_bits: 12
      gain_error: 0.015            # 1.5 %
      offset_a: 0.0                # zero-current output off its 2.5 V, as current (parkact identify estimates it)
      noise_std_a: 0.02            # assumed
    supply_sensor:                 # the actuator's supply rail into the MCU's ADC (assumed: not in the thesis)
      divider_ratio: 0.25          # 20 V -> 5 V: the automotive range up to an 18 V over-voltage fits
      adc_reference_v: 5.0
      adc_bits: 12                 # ~4.9 mV/count at the divider, ~20 mV on the rail
      noise_std_v: 0.02            # assumed
    thermal:                       # the automotive range, -40 ... +85 degC (module parkact_plant.thermal)
      ambient_c: 20.0              # motor, runners and grease; R and kt above are their 20 degC values
      copper_alpha_per_k: 0.00393  # R(T) = R20 (1 + alpha (T - 20)), copper
      # kt(T) = kt20 (1 + c (T - 20)): assumed ferrite magnets (a brushed motor of this size and
      # price), remanence -0.2 %/K; NdFeB would be about -0.12 %/K
      magnet_kt_coeff_per_k: -0.002
      # grease stiffens in the cold: the runners' frictions x factor below each edge (assumed,
      # from typical lithium-grease torque curves: x1.3 below 0 degC, x2 below -20 degC)
      cold_friction_below_c: [-20.0, 0.0]
      cold_friction_factor: [2.0, 1.3]
      # the winding, lumped with the motor it sits in (winding, iron, can: ~250 g, C = tau / R_th
      # = 60 J/K), one time constant to the ambient; assumed. A shift warms it ~0.1 K
      winding_resistance_k_per_w: 6.0
      winding_time_constant_s: 360.0
      winding_limit_c: 155.0       # insulation class F: the supervisor's I2t must act before this
    fault_levels:                  # the injected faults of the operating range (InjectFault 8-15)
      undervoltage_v: 5.0          # below the bridge's 5.5 V shutdown, above the magnet's drop-out
      crank_dip_v: 6.0             # a cold crank (ISO 16750-2 starting profile, shortened) ...
      crank_dip_s: 0.04            # ... for this long, then back to the nominal supply
      overvoltage_v: 18.0          # a jump start / regulator fault
      current_offset_a: 1.5        # the Hall sensor's zero drifted by this
      position_offset_m: 2.0e-3    # the pot's mounting slipped by this
      position_noise_m: 1.0e-3     # a worn track: this much extra noise ...
      position_noise_s: 0.05       # ... for this long
      # the reading drifting (a wiper's contact going): lower, so a controller holding the
      # reading drives the runner away from P; fast enough to show within the matrix's 0.6 s
      position_drift_m_per_s: -5.0e-3
    initial:
      spring_loaded: false         # power-up: cable at P, drive runner at s_load
      cable_position_m: 0.0
      supply_v: 12.0               # the vehicle's supply at power-up (a scenario may start at 9 V)
    seed: 1
    node:                          # the ROS adapter, not the physics
      timing: lockstep             # lockstep (publishes /clock, steps on each command) | realtime
      # lockstep: simulated seconds per wall-clock second (as Gazebo's real_time_factor); each
      # sample waits for its time on the wall clock. 0: unpaced, as fast as the loop can go
      real_time_factor: 1.0
      # paced, behind by up to this (a stall) the next samples go at once until back on time;
      # more, and the schedule starts afresh from now (a slip, counted on /diagnostics)
      pacing_max_lag_s: 0.05
      command_timeout_s: 0.02      # no command this long: bridge off, as a real H-bridge does
      # what the bridge does then. brake: the MCU on the plant side (alive: it runs this
      # watchdog) shorts the armature for watchdog_brake_s, then opens the bridge; a runner
      # cut mid-shift stops within ~2 mm. open: at once (what the BTS7960's pull-downs do when
      # the MCU itself stops): the motor coasts, in real time up to the 28 mm screw stop
      watchdog_reaction: brake
      watchdog_brake_s: 0.1
      # wall time without a command before lockstep free-runs (a dead controller: the watchdog
      # then acts on plant time). Long enough for a live controller descheduled on a busy
      # machine: at 0.2 s, a suite beside a real-time stack once free-ran a lockstep shift
      # (0.71 s instead of 0.14) and two lockstep runs differed. The fault matrix, the two-host
      # cut and the kill tests set their own (config/faults.yaml, config/twohost.yaml)
      lockstep_idle_s: 1.0
      # lockstep beside a recorder (/parkact/recorder/progress): never more than this ahead of
      # what it has written, so a recorder descheduled on a busy machine holds the simulation
      # rather than losing samples (the loop's writers keep 100); one silent for recorder_give_up_s
      # of wall time (stopped, killed) no longer holds it (counted: recorder_waits_given_up)
      recorder_lead_s: 0.05
      recorder_give_up_s: 5.0
      # lockstep: the executor (services, timers) runs this often beside the command; each run
      # rebuilds a wait set of every entity, ~0.3 ms here: every 2 ms it took 15 % of the loop
      housekeeping_s: 0.01
      realtime_fifo_priority: 50   # real time: SCHED_FIFO for the loop where permitted (0: never)
      # real time under SCHED_FIFO: the loop polls between ticks (a blocked vCPU halts and may
      # wake ms late) and blocks this long once a period (the kernel throttles a real-time task
      # busy more than 95 % of the time, for ~50 ms)
      realtime_rest_s: 1.0e-4
      # real time: within this long of a deadline the loop polls the clock alone, then ticks (an
      # empty take of a subscription costs ~14 us on a loaded machine: a tick started that late)
      realtime_final_approach_s: 3.0e-5
      realtime_stats_after_s: 2.0  # real time: the loop's timing figures leave out start-up (discovery)
      # a managed node: configure and activate itself once started (ros2 run); a launcher
      # (parkact up, sim) sets false and drives the transitions (/plant/change_state)
      autostart: true
      loop_figures_file: ""        # real time: the loop's figures as JSON to this file on shutdown
      diagnostics_period_s: 1.0
      # the loop's topics: reliable (re-sent after a lost sample or a cut link) | best_effort
      # (KEEP_LAST 1, nothing re-sent); both ends must agree. parkact twohost --loop-qos compares them
      loop_reliability: reliable
      # at its stop, the writers wait at most this long for their readers (a recorder behind)
      # to acknowledge what was sent, before they go (ManagedNode.flush_writers)
      stop_flush_s: 2.0
      truth_every_n: 1             # publish joint_states and plant/state every n periods
