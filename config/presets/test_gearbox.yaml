# The company's test gearbox, R <-> N stroke (thesis 3.3.3, 7.3).
plant:
  ros__parameters:
    load:
      gearbox: test_rn
