# los-ttc's size-prior test: obstacles 30 % larger than the camera's prior (0.26 m radius,
# prior 0.4 m diameter), 2 deg of bearing noise, 400 trials in every non-pursuer cell with
# speed ratio <= 1.0. Run: losavoid compare --suite docs/suites/size-larger.yaml --methods los-ttc
name: size-larger
trials: 400
noise_deg: 2.0
obstacle_radius: 0.26
size_prior: 0.4
families: [static, crossing, overtaking]
