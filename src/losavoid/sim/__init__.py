"""losavoid.sim."""
