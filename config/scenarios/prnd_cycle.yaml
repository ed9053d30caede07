description: "P -> R -> N -> D -> N -> R -> P on the extended stroke of presets/prnd.yaml (issue 17)"
duration_s: 3.2
params: [presets/prnd.yaml]
events:
  - {t: 0.40, gear: R}
  - {t: 0.80, gear: "N"}
  - {t: 1.20, gear: D}
  - {t: 1.60, gear: "N"}
  - {t: 2.00, gear: R}
  - {t: 2.40, gear: P}
