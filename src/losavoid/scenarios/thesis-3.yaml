# Thesis case 3 (Figure 3.4): line y = x; an obstacle approaches from the north-west in a
# straight line at 0.25 m/s (half the robot's speed), on a collision course: without
# avoidance both would reach (5, 5) at t = 14.1 s.
name: thesis-3
description: Line y = x; an obstacle from the north-west on a collision course at 0.25 m/s.
duration: 40.0          # s
dt: 0.01                # s
robot:
  start: {x: 0.0, y: 0.0, heading: 0.785398}
  speed: 0.5            # cruise, m/s: a small differential-drive robot
  speed_limits: [0.0, 0.7]
  turn_rate_limit: 2.0  # rad/s
path: {kind: line, start: {x: 0.0, y: 0.0}, heading: 0.785398}   # y = x
follower: {speed_p: 0.5, heading_p: 2.0, lookahead: 0.5, turn_rate_limit: 0.5}  # b = 0.5 rad/s
# range_ahead releases avoidance once the obstacle is abeam: with plain `range` the robot,
# turning right to keep the obstacle on its left, runs along with an obstacle that moves
# the same way and is herded away from its path (try it: `trigger: range`).
avoidance: {gain: 1.5, trigger: range_ahead, detection_radius: 2.0}   # detect earlier: it moves
safety_distance: 0.3    # dsf, m
obstacles:
  - {start: {x: 2.5, y: 7.5}, velocity: {x: 0.176777, y: -0.176777}}
