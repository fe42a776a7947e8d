"""losavoid.laws."""
