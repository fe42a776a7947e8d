# The standard suite's cells seen through a camera's field of view: 60 deg either side of the
# heading (a 120 deg lens), 2 deg of bearing noise, 50 trials per cell; every method senses
# only within it. Run: losavoid compare --suite docs/suites/fov-60.yaml
name: fov-60
trials: 50
noise_deg: 2.0
angles: [30, 90, 150]
field_of_view_deg: 60
