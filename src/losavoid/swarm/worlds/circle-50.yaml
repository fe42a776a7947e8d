name: circle-50
description: fifty robots on a 12 m circle, each to the antipodal point
duration: 150
dt: 0.05
robots:
  pattern: {kind: circle_swap, n: 50, radius: 12.0}
