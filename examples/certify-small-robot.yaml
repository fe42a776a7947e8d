# A realistic small robot (docs/theory.md conventions, SI units, radians).
# losavoid certify examples/certify-small-robot.yaml [--json] [--design] [--reach --out DIR]
robot:
  speed_min: 0.2                # Vr_min, m/s
  speed_max: 0.5                # Vr_max, m/s
  turn_rate_limit: 2.0          # rad/s
  tracking_turn_rate_bound: 0.2 # b, rad/s
  speed_error: 0.0              # dv, m/s
  turn_rate_error: 0.05         # dpsi, rad/s
obstacle:
  speed_max: 0.02               # Vo_max, m/s
safety_distance: 0.3            # dsf, m
detection_radius: 2.0           # R, m
law:
  gain: 1.2                     # k, 1/s
  dd: 0.5                       # rad
  cd: 0.3                       # rad
  lambda_v: 0.1                 # 1/s
