# The automotive operating range and part-to-part spread: what `parkact sweep` samples
# (module parkact_sim.sweep). Every number here is assumed (the thesis had one prototype at
# 12 V and room temperature); the comment says from what.
operating_range:
  supply_v: [9.0, 16.0]          # a 9 V cold start to a 16 V charging system (ISO 16750-2 code C/D)
  ambient_c: [-40.0, 85.0]       # the passenger-car range outside the engine bay
  nominal_supply_v: 12.0
  nominal_ambient_c: 20.0
  # the thesis's two measured motor sets: the chosen one (config/plant.yaml) and the filtered test
  motor_sets:
    chosen: ""
    filtered_test: presets/motor_filtered_test.yaml

# per plant parameter (dotted name under the plant's ros__parameters):
#   {dist: normal, rel_sigma: s}   x_nominal * (1 + N(0, s)), cut at 3 sigma
#   {dist: uniform, rel: r}        x_nominal * U(1 - r, 1 + r)
#   {dist: normal, abs_sigma: s}   x_nominal + N(0, s), cut at 3 sigma (offsets)
tolerances:
  motor.resistance_ohm: {dist: normal, rel_sigma: 0.033}            # +-10 % at 3 sigma, a motor datasheet's
  motor.inductance_h: {dist: normal, rel_sigma: 0.066}              # +-20 %
  motor.torque_constant_nm_per_a: {dist: normal, rel_sigma: 0.033}  # +-10 %
  motor.inertia_kg_m2: {dist: normal, rel_sigma: 0.033}
  runners.friction_static_nm: {dist: uniform, rel: 0.3}             # grease, fits, wear
  runners.friction_dynamic_nm: {dist: uniform, rel: 0.3}
  runners.cable_friction_static_n: {dist: uniform, rel: 0.3}
  runners.cable_friction_dynamic_n: {dist: uniform, rel: 0.3}
  spring.preload_m: {dist: normal, rel_sigma: 0.02}                 # +-6 % (free length and seat)
  spring.stiffness_n_per_m: {dist: normal, rel_sigma: 0.033}        # +-10 %, DIN 2095 grade 2
  load.gearbox_scale: {dist: uniform, rel: 0.2}                     # the gearbox's detent spread
  position_sensor.zero_offset_m: {dist: normal, abs_sigma: 0.05e-3} # pot mounting
  current_sensor.gain_error: {dist: normal, abs_sigma: 0.005}       # ACS712: +-1.5 % total
  current_sensor.offset_a: {dist: normal, abs_sigma: 0.05}
  supply_sensor.divider_ratio: {dist: normal, rel_sigma: 0.0033}    # 1 % resistors

# what each sample must do; a miss is a failure, listed with the parameters that made it
limits:
  overshoot_frac: 0.02           # of the stroke (the issue's 2 %)
  final_error_m: 50.0e-6
  # the emergency return, from the supply's loss until the cable is at P on the spring alone:
  # assumed 0.3 s (a park lock must engage before a car rolling from rest gains speed)
  emergency_return_s: 0.3
  at_p_m: 0.1e-3                 # "at P": within this of P
  settle_band_m: 0.1e-3          # a shift's time: until the cable stays this close (parkact tune's band)
  shift_horizon_s: 0.6           # a shift not READY in its gear after this: not reached
  spring_loading_horizon_s: 1.0

# corners: every combination of the operating range's ends and the motor sets, plus the
# nominal point of each motor set (parts at their nominal values)
