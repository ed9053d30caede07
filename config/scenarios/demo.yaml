# The main job: spring loading, not-P, P, not-P, power loss -> emergency return to P.
description: "spring loading, P -> not-P -> P -> not-P, then power loss (the spring returns the cable to P)"
duration_s: 2.0
events:
  - {t: 0.40, gear: notP}
  - {t: 0.80, gear: P}
  - {t: 1.20, gear: notP}
  - {t: 1.60, fault: power_loss}
