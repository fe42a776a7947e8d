# The standard encounter (standard-encounter.yaml), 200,000 trials: the obstacle, at 0.5 m/s,
# would meet the robot 10 s in, coming from a direction drawn uniformly per trial.
#   losavoid sweep bench/sweep-standard-encounter.yaml --out out/standard.parquet
name: standard-encounter
base: standard-encounter.yaml
fixed:
  obstacles.0.collision_time: 10.0
axes:
  obstacles.0.heading: {uniform: {low: -3.141592653589793, high: 3.141592653589793}}
trials: 200000
seed: 20261215
chunk_size: 10000
