description: "power-up spring loading only (door opening)"
duration_s: 0.6
events: []
