description: "the thesis's no-load test (7.1): no gearbox, runners only"
duration_s: 1.6
plant: {load: {gearbox: none}}
controller: {load_profile: customer}
events:
  - {t: 0.40, gear: notP}
  - {t: 0.80, gear: P}
  - {t: 1.20, gear: notP}
