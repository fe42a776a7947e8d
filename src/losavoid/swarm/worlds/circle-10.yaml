name: circle-10
description: ten robots on a 5 m circle, each to the antipodal point (a symmetric swap)
duration: 80
dt: 0.05
robots:
  pattern: {kind: circle_swap, n: 10, radius: 5.0}
