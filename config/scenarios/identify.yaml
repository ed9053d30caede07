# The excitation for `parkact identify`: run it on the rig (parkact record) or the simulation
# (parkact sim --scenario identify --record). 4 s. Spring loading at power-up (high current
# at low speed: R, kt; the spring's force: F0), three shifts each way (acceleration, the
# back-EMF at speed and the gearbox's detent: J, kt, i0, beta, the frictions, the gearbox's
# scale), rests between them (the current sensor's offset), then power loss: the spring alone
# returns the cable to P, back-driving the motor with the bridge off (F0, J and the frictions
# without the motor's current). The controller's moves are all at full voltage: the motor
# inductance shows only in the first period of each (tau = L / R = 0.26 ms, 1 ms samples), so
# L comes out unidentified with the chosen motor set and identified with the 5.2 mH one.
description: "identification excitation: spring loading, three P <-> not-P cycles, power loss"
# The moves into P have gains of their own (the shipped ones before their reference went from
# 0.1374 to 0.14 m/s): an excitation is part of the
# experiment and must not change when the production gains are retuned. A set tuned against the
# corners (parkact tune --corners) strikes the P block at 0.18-0.23 m/s, not 0.12-0.15 m/s, and
# the fit has to realign the model at that impact: on tests/test_identify.py's hidden plant it
# left R 5.7 % high, F0 8 % low and J 8 % low. With these, R, kt, F0 and J come back within 0.5 %.
controller:
  gains:
    not_p_to_p: {kp: 178900.0, ki: 12.11, kd: 12.38, max_speed_m_s: 0.1374, max_accel_m_s2: 19.83, max_decel_m_s2: 19.83}
duration_s: 4.0
events:
  - {t: 0.40, gear: notP}
  - {t: 0.80, gear: P}
  - {t: 1.20, gear: notP}
  - {t: 1.60, gear: P}
  - {t: 2.00, gear: notP}
  - {t: 2.40, gear: P}
  - {t: 2.80, gear: notP}
  - {t: 3.30, fault: power_loss}
