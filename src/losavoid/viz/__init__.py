"""losavoid.viz."""
