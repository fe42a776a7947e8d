# size-larger.yaml (obstacles 30 % larger than the prior) with los-ttc's 4 s look-ahead and half
# a standard deviation of velocity margin, 50 trials per cell (the first 50 of size-larger's).
# Run: losavoid compare --suite docs/suites/ttc-h4m05-larger.yaml --methods los-ttc
name: ttc-h4m05-larger
trials: 50
noise_deg: 2.0
obstacle_radius: 0.26
size_prior: 0.4
families: [static, crossing, overtaking]
method_settings:
  los-ttc: {horizon: 4.0, velocity_margin: 0.5}
