# los-ttc with a 4 s look-ahead and half a standard deviation of velocity margin (the defaults:
# 8 s, 1), on the standard suite's cells, 50 trials per cell (the first 50 of the standard
# suite's 200: the same encounters). Run: losavoid compare --suite docs/suites/ttc-h4m05.yaml
# --methods los-ttc
name: ttc-h4m05
trials: 50
noise_deg: 2.0
angles: [30, 90, 150]
method_settings:
  los-ttc: {horizon: 4.0, velocity_margin: 0.5}
