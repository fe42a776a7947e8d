# The standard suite's cells at 5 deg of bearing noise (the size: sqrt(2) times it), 100 trials
# per cell. Run: losavoid compare --suite docs/suites/stress-5.yaml
name: stress-5
trials: 100
noise_deg: 5.0
angles: [30, 90, 150]
