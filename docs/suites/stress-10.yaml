# The standard suite's cells at 10 deg of bearing noise (the size: sqrt(2) times it), 100 trials
# per cell. Run: losavoid compare --suite docs/suites/stress-10.yaml
name: stress-10
trials: 100
noise_deg: 10.0
angles: [30, 90, 150]
