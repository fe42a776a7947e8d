"""losavoid.experiments."""
