# Thesis case 1 (Figure 3.2): circular path, static obstacle on the path.
name: thesis-1
description: Circle of radius 3 m about the origin, travelled counter-clockwise; a static obstacle on it at 135 deg.
duration: 35.0          # s: one lap (37.7 s) less the approach
dt: 0.01                # s
robot:
  start: {x: 3.0, y: 0.0, heading: 1.570796}
  speed: 0.5            # cruise, m/s: a small differential-drive robot
  speed_limits: [0.0, 0.7]
  turn_rate_limit: 2.0  # rad/s
path: {kind: circle, center: {x: 0.0, y: 0.0}, radius: 3.0, direction: ccw}
follower: {speed_p: 0.5, heading_p: 2.0, lookahead: 0.5, turn_rate_limit: 0.5}  # b = 0.5 rad/s
avoidance: {gain: 1.5, trigger: range, detection_radius: 1.5}   # k (1/s), R (m)
safety_distance: 0.3    # dsf, m
obstacles:
  - {start: {x: -2.12132, y: 2.12132}}   # on the circle, static
