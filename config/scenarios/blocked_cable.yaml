description: "the cable blocked at P, then not-P asked: overcurrent / stall trip, motor off"
duration_s: 1.2
events:
  - {t: 0.35, fault: cable_blocked}
  - {t: 0.40, gear: notP}
