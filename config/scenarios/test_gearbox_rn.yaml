description: "the test gearbox of the thesis (3.3.3, 7.3), R -> N -> R over its 10.45 mm stroke"
duration_s: 1.4
plant: {load: {gearbox: test_rn}, cable: {not_p_position_m: 10.45e-3}}
controller:
  load_profile: test_gearbox
  positions: {not_p_m: 10.45e-3}
  gear_hysteresis: {not_p_enter_m: 9.5e-3, not_p_leave_m: 8.5e-3}
events:
  - {t: 0.40, gear: notP}
  - {t: 0.90, gear: P}
