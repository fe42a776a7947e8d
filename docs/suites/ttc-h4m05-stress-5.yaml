# stress-5.yaml (5 deg of bearing noise) with los-ttc's 4 s look-ahead and half a standard
# deviation of velocity margin, 50 trials per cell (the first 50 of stress-5's).
# Run: losavoid compare --suite docs/suites/ttc-h4m05-stress-5.yaml --methods los-ttc
name: ttc-h4m05-stress-5
trials: 50
noise_deg: 5.0
angles: [30, 90, 150]
method_settings:
  los-ttc: {horizon: 4.0, velocity_margin: 0.5}
