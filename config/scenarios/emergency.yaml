description: "power lost while shifting P -> not-P; the spring returns the cable to P"
duration_s: 1.2
events:
  - {t: 0.40, gear: notP}
  - {t: 0.45, fault: power_loss}
