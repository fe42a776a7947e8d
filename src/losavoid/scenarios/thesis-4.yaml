# Thesis case 4 (Figure 3.5): as case 3, the obstacle coming from the north instead,
# at 0.25 m/s, again on a collision course at (5, 5), t = 14.1 s.
name: thesis-4
description: Line y = x; an obstacle from the north on a collision course at 0.25 m/s.
duration: 40.0          # s
dt: 0.01                # s
robot:
  start: {x: 0.0, y: 0.0, heading: 0.785398}
  speed: 0.5            # cruise, m/s: a small differential-drive robot
  speed_limits: [0.0, 0.7]
  turn_rate_limit: 2.0  # rad/s
path: {kind: line, start: {x: 0.0, y: 0.0}, heading: 0.785398}   # y = x
follower: {speed_p: 0.5, heading_p: 2.0, lookahead: 0.5, turn_rate_limit: 0.5}  # b = 0.5 rad/s
# range_ahead, as in case 3: release once the obstacle is abeam (plain `range` works too,
# min separation 0.78 m, but holds avoidance until the obstacle is 2 m behind and the robot
# loops back to its path).
avoidance: {gain: 1.5, trigger: range_ahead, detection_radius: 2.0}
safety_distance: 0.3    # dsf, m
obstacles:
  - {start: {x: 5.0, y: 8.535534}, velocity: {x: 0.0, y: -0.25}}
