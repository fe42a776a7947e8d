# A scenario written from docs/scenarios.md alone (no built-in copied): an L-shaped
# waypoint path, a static 0.3 m disc just beside the first leg, and a walker crossing the
# second leg. The follower's turn-rate bound b (follower.turn_rate_limit) is left at its
# default; see docs/scenarios.md, "Path follower", for why that default matters.
# losavoid run examples/first-hour-l-path.yaml --out out/first-hour
name: first-hour-l-path
description: L-shaped waypoint path, a static disc beside the first leg, a crossing walker.
duration: 40.0          # s
dt: 0.02                # s
robot:
  start: {x: 0.0, y: 0.0, heading: 0.0}
  speed: 0.5            # cruise, m/s
  speed_limits: [0.1, 0.8]  # m/s; a positive minimum lets `losavoid certify` use this file
  turn_rate_limit: 2.5  # rad/s
path: {kind: waypoints, points: [[0, 0], [8, 0], [8, 8]]}
avoidance: {gain: 1.5, trigger: range, detection_radius: 1.5}
safety_distance: 0.3    # m
obstacles:
  - {start: {x: 4.0, y: 0.1}, radius: 0.3}                  # static disc, 0.1 m off the leg
  - {start: {x: 11.0, y: 5.0}, kind: waypoints, waypoints: [[5.0, 5.0]], speed: 0.4}  # walker
sensor: {bearing_noise: 0.02}
