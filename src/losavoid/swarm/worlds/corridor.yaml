name: corridor
description: ten robots from each end of a 16 m long, 3 m wide corridor (two-way traffic)
duration: 120
dt: 0.05
robots:
  pattern: {kind: corridor, n_per_side: 10, length: 16.0, width: 3.0, spacing: 1.0}
