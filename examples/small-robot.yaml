# The small robot of certify-small-robot.yaml as a scenario: a static disc beside a line path.
# Its certificate covers static obstacles: losavoid certify examples/small-robot.yaml --reach
name: small-robot
duration: 30.0
dt: 0.02
robot:
  start: {x: 0.0, y: 0.0, heading: 0.0}
  speed: 0.3
  speed_limits: [0.2, 0.5]
  turn_rate_limit: 2.0
path: {kind: line}
follower: {turn_rate_limit: 0.2}
avoidance: {gain: 1.0, detection_radius: 2.0}
safety_distance: 0.3
obstacles:
  - {start: {x: 5.0, y: 0.2}, radius: 0.2}
