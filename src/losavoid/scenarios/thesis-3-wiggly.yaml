# Thesis case 3 as run on the robot (Figure 5.3): the obstacle was pushed by hand, so its path
# wiggles about the straight collision course of `thesis-3` (line y = x; from the north-west at
# 0.25 m/s). Here the wiggle is scripted: waypoints up to 0.12 m either side of that course.
name: thesis-3-wiggly
description: Line y = x; an obstacle pushed by hand from the north-west, wiggling about a collision course.
duration: 40.0          # s
dt: 0.01                # s
robot:
  start: {x: 0.0, y: 0.0, heading: 0.785398}
  speed: 0.5            # cruise, m/s
  speed_limits: [0.0, 0.7]
  turn_rate_limit: 2.0  # rad/s
path: {kind: line, start: {x: 0.0, y: 0.0}, heading: 0.785398}   # y = x
follower: {speed_p: 0.5, heading_p: 2.0, lookahead: 0.5, turn_rate_limit: 0.5}
avoidance: {gain: 1.5, trigger: range_ahead, detection_radius: 2.0}
safety_distance: 0.3    # dsf, m
obstacles:
  - start: {x: 2.5, y: 7.5}
    kind: waypoints
    speed: 0.25         # m/s, as thesis-3
    waypoints: [[3.087, 7.026], [3.49, 6.369], [4.176, 5.994], [4.579, 5.336], [5.222, 4.919], [5.597, 4.233], [6.248, 3.823], [6.686, 3.201], [7.344, 2.798], [7.768, 2.161], [8.39, 1.723], [8.793, 1.065], [9.437, 0.648], [9.925, 0.075]]
