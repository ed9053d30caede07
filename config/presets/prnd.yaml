# P, R, N, D on an extended stroke (issue 17; the thesis's conclusion asks for "further driving
# modes besides P and not P ... by extending the mechanical cable stroke"). Assumed: the
# positions 8 mm apart (an automatic's manual-valve detents are 7-10 mm apart), so D at 24 mm;
# the screw travel and the pot lengthened to match (43 mm, 45 mm); each segment's detent the
# customer gearbox's (15 N -> 60 N over its first half, then 15 N). Use with --params for all
# three nodes: `parkact sim --scenario prnd_cycle` sets it itself.
plant:
  ros__parameters:
    transmission: {drive_runner_max_m: 43.0e-3}
    position_sensor: {stroke_m: 45.0e-3}
    cable: {not_p_position_m: 24.0e-3}
    load: {gearbox: prnd}
controller:
  ros__parameters:
    gears: ["P", "R", "N", "D"]      # quoted: a ROS params file reads a bare N as false
    supervisor: {position_sensor_max_m: 44.0e-3}
    gains:                           # `parkact tune --params config/presets/prnd.yaml` (both motor sets, every move of each class)
      p_to_not_p: {kp: 29660.0, ki: 105.0, kd: 168.7, max_speed_m_s: 0.2285, max_accel_m_s2: 19.92, max_decel_m_s2: 2.291}
      gear_to_gear: {kp: 29310.0, ki: 17.07, kd: 182.1, max_speed_m_s: 0.234, max_accel_m_s2: 6.919, max_decel_m_s2: 2.284}
    # out of P the braking curve (config/controller.yaml laws; its p_to_not_p gains above serve
    # `laws: {p_to_not_p: pid}`). gear_to_gear on the curve took 1.20 x bang-bang at worst against
    # its PID's 1.27 x; it stays on the tuned PID
selector:
  ros__parameters:
    gears: ["P", "R", "N", "D"]      # quoted: a ROS params file reads a bare N as false
