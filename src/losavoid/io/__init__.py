"""Input and output plumbing: atomic writes, output locks, bounded input files, YAML with
one-line errors, size caps, Arrow columns and the trajectory file."""
