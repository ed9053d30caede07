description: "the selector's vehicle interlocks on P/R/N/D (issue 17): each rule refuses, then allows"
duration_s: 3.2
params: [presets/prnd.yaml]
# the vehicle's signals from 0.3 s on (before them, on this bench, no interlock applies); the
# gear requests go out live at their time, so run it paced (the default): unpaced, a request
# leaves when the runner has seen its time, later in sim time. `parkact sim --scenario interlocks
# --json` gives each request's decision in its phase
events:
  - {t: 0.30, vehicle: {speed_kph: 0.0, brake: false, ignition: true}}
  - {t: 0.40, gear: D}                                                  # refused: the brake is released
  - {t: 0.50, vehicle: {speed_kph: 0.0, brake: true, ignition: true, invalid: [brake]}}
  - {t: 0.60, gear: D}                                                  # refused: the brake signal is invalid
  - {t: 0.70, vehicle: {speed_kph: 0.0, brake: true, ignition: true}}
  - {t: 0.80, gear: D}                                                  # accepted (P -> D: ~0.22 s)
  - {t: 1.30, vehicle: {speed_kph: 20.0, brake: false, ignition: true}}
  - {t: 1.40, gear: R}                                                  # refused: R at 20 km/h forward
  - {t: 1.60, gear: P}                                                  # refused: P above 3 km/h
  - {t: 1.80, vehicle: {speed_kph: 2.0, brake: true, ignition: true}}
  - {t: 1.90, gear: "N"}                                                # accepted
  - {t: 2.40, vehicle: {speed_kph: 0.0, brake: false, ignition: false}} # auto-P at ignition off
