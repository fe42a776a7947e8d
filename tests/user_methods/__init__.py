"""Avoidance methods defined outside the package, registered the way a user's would be."""
