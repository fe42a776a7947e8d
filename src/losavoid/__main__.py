"""``python -m losavoid``: the command line (the rig starts its processes this way)."""

from losavoid.cli.app import main

main()
