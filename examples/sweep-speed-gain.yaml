# Safety-violation rate of the LOS-angle law over obstacle speed ratio x gain k.
#
# Base: thesis case 4 (line y = x at 0.5 m/s, range_ahead trigger, R = 2 m,
# dsf = 0.3 m, turn rate limit 2 rad/s). Every trial is an encounter: the
# obstacle is put on a collision course that would meet the robot 14 s in
# (obstacles.0.collision_time), missing it by a random lateral offset, from a
# random direction, with bearing noise on.
#
#   losavoid sweep examples/sweep-speed-gain.yaml --out out/speed-gain.parquet
#   losavoid sweep-plot out/speed-gain.parquet --x obstacles.0.speed_ratio \
#       --y avoidance.gain --metric safety_violation
name: speed-ratio-x-gain
base: thesis-4
fixed:
  duration: 30.0                    # s (3000 steps at dt = 0.01 s)
  sensor.bearing_noise: 0.05        # rad (std), about 3 degrees
  obstacles.0.collision_time: 14.0  # s: where the robot would be at t = 14 s
axes:
  obstacles.0.speed_ratio: {values: [0.25, 0.5, 0.75, 1.0, 1.25, 1.5]}
  avoidance.gain: {values: [0.5, 1.0, 1.5, 2.0, 3.0]}
  obstacles.0.heading: {uniform: {low: -3.141593, high: 3.141593}}   # rad, any direction
  obstacles.0.miss_distance: {uniform: {low: -0.5, high: 0.5}}       # m, left of the robot positive
trials: 400                         # per grid point: 30 points, 12,000 trials
seed: 20261214
chunk_size: 1000
