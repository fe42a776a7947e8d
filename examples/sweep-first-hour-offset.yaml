# Safety-violation rate on examples/first-hour-l-path.yaml against the static disc's lateral
# offset from the path's first leg (m), with the follower's turn-rate bound b at its default.
#
#   losavoid sweep examples/sweep-first-hour-offset.yaml --out out/fh-offset.parquet
#   losavoid sweep-plot out/fh-offset.parquet --x obstacles.0.start.y --metric safety_violation
name: first-hour-offset
base: first-hour-l-path.yaml
axes:
  obstacles.0.start.y: {values: [-0.5, -0.4, -0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6]}
trials: 50                          # per offset: 18 offsets, 900 trials (bearing noise 0.02 rad)
seed: 20261215
chunk_size: 300
