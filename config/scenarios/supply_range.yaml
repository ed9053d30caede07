description: "the supply across the automotive range: spring loading and shifts at a 9 V cold start, a cranking dip mid-shift, a slow rise to 16 V, an 18 V over-voltage"
duration_s: 2.6
plant:
  initial: {supply_v: 9.0}
  thermal: {ambient_c: -20.0}
events:
  - {t: 0.50, gear: notP}
  - {t: 0.90, gear: P}
  - {t: 0.94, fault: cranking_dip}
  - {t: 1.20, supply_v: 16.0, ramp_s: 0.4}
  - {t: 1.70, gear: notP}
  - {t: 2.05, fault: overvoltage}
  - {t: 2.10, gear: P}
