"""losavoid.certify."""
