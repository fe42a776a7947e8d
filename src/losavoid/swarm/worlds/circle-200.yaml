name: circle-200
description: two hundred robots on a 30 m circle, each to the antipodal point
duration: 300
dt: 0.05
robots:
  pattern: {kind: circle_swap, n: 200, radius: 30.0}
