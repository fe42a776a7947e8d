# Thesis case 3 with its obstacle given a 0.2 m radius (a point has no apparent size) and
# the camera-only law los-ttc: losavoid run examples/thesis-3-ttc.yaml, losavoid sil ...
name: thesis-3-ttc
description: Thesis case 3 with a 0.2 m obstacle and the camera-only law los-ttc.
duration: 40.0
dt: 0.01
robot:
  start:
    x: 0.0
    y: 0.0
    heading: 0.785398
  speed: 0.5
  speed_limits:
  - 0.0
  - 0.7
  turn_rate_limit: 2.0
  tracking_error:
    speed: 0.0
    turn_rate: 0.0
    kind: random
path:
  kind: line
  start:
    x: 0.0
    y: 0.0
  heading: 0.785398
follower:
  speed_p: 0.5
  speed_i: 0.0
  heading_p: 2.0
  lookahead: 0.5
  cross_i: 0.0
  turn_rate_limit: 0.5
  integrator_limit: 5.0
avoidance:
  method: los-ttc
  detection_radius: 2.0
safety_distance: 0.3
obstacles:
- start:
    x: 2.5
    y: 7.5
  radius: 0.2
  kind: constant
  velocity:
    x: 0.176777
    y: -0.176777
sensor:
  bearing_noise: 0.0
  delay: 0.0
rejoin_tolerance: 0.1
