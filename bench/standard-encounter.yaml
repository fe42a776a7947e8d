# The standard encounter of the engine benchmarks (bench/bench_sweep.py): the robot holds
# course at 1 m/s; one obstacle at constant velocity; range trigger R = 2 m, k = 1.5,
# bearing noise 0.035 rad, dt = 0.01 s, 2000 steps. The sweep file puts the obstacle on a
# collision course from a random direction.
name: standard-encounter
duration: 20.0
dt: 0.01
robot:
  start: {x: 0.0, y: 0.0, heading: 0.0}
  speed: 1.0
  speed_limits: [0.0, 2.0]
  turn_rate_limit: 3.0
path: {kind: none}
avoidance: {gain: 1.5, trigger: range, detection_radius: 2.0}
safety_distance: 0.3
obstacles:
  - start: {x: 10.0, y: 5.0}
    velocity: {x: 0.0, y: -0.5}
sensor: {bearing_noise: 0.035}
