# Thesis case 2 (Figure 3.3): straight line y = x from the origin, static obstacle at (5, 5).
name: thesis-2
description: Line y = x from the origin; a static obstacle on the path at (5, 5).
duration: 40.0          # s
dt: 0.01                # s
robot:
  start: {x: 0.0, y: 0.0, heading: 0.785398}
  speed: 0.5            # cruise, m/s: a small differential-drive robot
  speed_limits: [0.0, 0.7]
  turn_rate_limit: 2.0  # rad/s
path: {kind: line, start: {x: 0.0, y: 0.0}, heading: 0.785398}   # y = x
follower: {speed_p: 0.5, heading_p: 2.0, lookahead: 0.5, turn_rate_limit: 0.5}  # b = 0.5 rad/s
avoidance: {gain: 1.5, trigger: range, detection_radius: 1.5}   # k (1/s), R (m)
safety_distance: 0.3    # dsf, m
obstacles:
  - {start: {x: 5.0, y: 5.0}}
