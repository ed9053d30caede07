# `parkact identify` / `parkact validate`: settings of the fit and the pass marks of validation.
max_factor: 5.0               # each parameter within [base / this, base x this]
max_factor_of: {L: 50.0}      # ... except these: the thesis's two motor sets differ 28x in L (0.184 / 5.2 mH)
max_offset_a: 1.0             # the current sensor's offset within +- this
starts: 3                     # least-squares starts: the base values, then random within half the bounds
electrical_start: true        # one more: R, L, kt from the armature's equation by linear least squares (identify.electrical_start)
diff_step: 0.05               # finite-difference step on log(parameter): 5 % (the model's stick-slip is not smooth below)
basin_diff_step: 0.02         # one more start from the base values: first with this finer step (it finds the basin), then on with diff_step (0: none)
max_nfev: 60                  # evaluations per start
rest_periods: 20              # undriven periods before a move that count as rest: the model is set where the sensor saw the runner
unidentified_factor: 1.5      # a 95 % interval wider than x/ this: not excited, reported unidentified
unidentified_offset_a: 0.1    # the same for the current offset, A
max_correlation: 0.95         # pairs correlated beyond this are named
validate:                     # NRMSE (RMS error over the measured range) a model must stay under
  position: 0.03
  current: 0.08
inseparable_correlation: 0.99 # beyond this the less determined of the two is kept at its base value (unidentified)
supply_median_periods: 21     # the measured supply through a centred median before it drives the model
# fitted unless --free says otherwise. Not i0: in this model the no-load current is a Coulomb
# torque kt i0 beside the drive side's dynamic friction, and no recording separates the two;
# it stays at its base value (identify it with --free i0 and the friction fixed). Not beta: the
# experiment's moves run at full voltage, where the viscous torque and the Coulomb friction
# act together at nearly one speed; fitted, it came out 20-110 % off in 5 of 10 hidden plants
# (whose beta was the base value) and pulled R and the friction with it. Both stay at their base
# values, their uncertainty counted in the others' intervals (held_prior below)
free: [R, L, kt, J, friction_static, friction_dynamic, cable_friction_static, cable_friction_dynamic,
       F0, gearbox_scale, current_offset]
shoot_every_periods: 20       # within a drive, the model is set to the measured position (and speed, below) and current this often (multiple shooting)
# the speed for it: a centred difference over twice this many periods; 0: the model keeps its own.
# 0, because at the hidden plant's true values the difference's noise (0.9 mm/s from the pot's
# 3.7 um) and its truncation error made 6x the cost of the model's own speed: each reset is a
# back-emf step the current answers (13.3k against 80.9k, residual current 29 mA against 103 mA)
speed_half_periods: 0
# `parkact bench identify --cases N`: N hidden plants drawn at random (seeded), as issue 15's
# validation says: each factor uniform in [lo, hi] times the base value; and the tolerance each
# estimate is judged by (relative)
study:
  factors: {R: [0.7, 1.3], L: [0.3, 3.0], J: [0.8, 1.2], F0: [0.8, 1.2], friction_static: [0.5, 1.5],
            friction_dynamic: [0.5, 1.5], cable_friction_static: [0.5, 1.5], cable_friction_dynamic: [0.5, 1.5]}
  tolerance: {R: 0.05, kt: 0.05, F0: 0.05, friction_dynamic: 0.05, J: 0.15, L: 0.15, beta: 0.15, friction_static: 0.15}
# the intervals: "ar1" (s^2 (J^T J)^-1 widened for the residuals' lag-1 correlation) or "segments"
# (also the cluster-robust estimate over the moves, and the larger of the two)
covariance: segments
bootstrap: 4                  # synthetic recordings at the estimate refitted for its intervals (0: none; see identify._bootstrap_rms)
bootstrap_start_jitter: 0.03  # each refit starts off the estimate (the copy's truth) by up to this on log(parameter), uniform (0: at the estimate)
bootstrap_starts: 2           # ... this many times, the lowest cost kept (identify._bootstrap_rms says why)
# the 95 % interval's half-width: Student's t for the Welch-Satterthwaite degrees of freedom of
# the combined spread (G - 1 for G moves, N for N copies: few; JCGM 100:2008 G.4), or (false) 1.96
effective_dof: true
# what is known of each parameter before the fit, as a relative half-range (a uniform on the
# factor): a parameter the recording leaves unidentified is held at its base value, and its
# uncertainty joins the others' intervals through their sensitivity to it (identify._consider_sd).
# Assumed: the frictions and the viscous term are known to +-50 % before a rig is measured
# (grease, fits, wear: the thesis estimated them by hand), the gearbox's load to +-30 %, the
# motor's constants to +-20 % (a datasheet's +-10 % and the winding's temperature), L to x3
held_prior: {R: 0.2, kt: 0.2, J: 0.2, F0: 0.2, L: 2.0, beta: 0.5, friction_static: 0.5, friction_dynamic: 0.5,
             cable_friction_static: 0.5, cable_friction_dynamic: 0.5, gearbox_scale: 0.3, current_offset: 0.5}
