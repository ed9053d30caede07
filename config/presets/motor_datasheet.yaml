# Thesis table 2.1: the datasheet resistance (inductance from the chosen set).
plant:
  ros__parameters:
    motor:
      resistance_ohm: 0.32
