# Thesis 5.1, the parameters from the filtered no-load current (R 1.1 ohm, L 5.2 mH).
plant:
  ros__parameters:
    motor:
      resistance_ohm: 1.1
      inductance_h: 5.2e-3
