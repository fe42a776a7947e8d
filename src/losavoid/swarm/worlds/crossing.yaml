name: crossing
description: two flows of 20 robots (2 abreast, 1.2 m apart) crossing at right angles
duration: 120
dt: 0.05
robots:
  pattern: {kind: crossing, flows: 2, n_per_flow: 20, lanes: 2, spacing: 1.2, distance: 10.0}
