# Driver gear-request validation and the /parkact/shift action.
selector:
  ros__parameters:
    shift_timeout_s: 10.0     # wall time an action goal may take (lockstep runs faster than real time)
    # started by hand: refuse to start beside another /selector on the domain (two would send
    # the controller a Shift goal each for one request); the launcher, which checked the domain
    # before it started anything, sets false
    check_namesakes: true
    gears: [P, notP]          # the gears the actuator offers (as the controller's gears; presets/prnd.yaml: [P, R, N, D])
    # the vehicle interlocks (parkact_selector.interlocks), from /parkact/vehicle (VehicleState)
    interlocks:
      # true: no vehicle signals (never received, or stale) is no permission: leaving P and
      # P itself are refused. false (this simulated bench): the rules apply once signals came
      require_vehicle: false
      brake_to_leave_p: true        # leave P only with the brake pressed
      p_max_speed_kph: 3.0          # P only below this ...
      p_defer: false                # ... else refused; true: held until the speed drops ...
      p_defer_timeout_s: 5.0        # ... for at most this long
      r_max_speed_kph: 5.0          # R refused above this forward, D above it backward
      auto_p_on_ignition_off: true  # a valid ignition off asks for P (subject to the speed rule)
      # with the ignition validly off, any gear but P is refused (an unknown ignition is no
      # reason): a lever held in R, asked again by the CAN bridge while the auto-P was on its
      # way, took the car back out of P on a loaded machine (tests/test_can_prnd.py)
      only_p_with_ignition_off: true
      vehicle_timeout_s: 0.05       # signals older than this are missing (five 10 ms CAN cycles)
