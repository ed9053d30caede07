description: "three P <-> not-P cycles with the spring loaded"
duration_s: 2.8
events:
  - {t: 0.40, gear: notP}
  - {t: 0.80, gear: P}
  - {t: 1.20, gear: notP}
  - {t: 1.60, gear: P}
  - {t: 2.00, gear: notP}
  - {t: 2.40, gear: P}
