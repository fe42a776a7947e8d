"""losavoid: collision avoidance for unicycle robots from the line-of-sight angle alone."""

__version__ = "0.1.0"
