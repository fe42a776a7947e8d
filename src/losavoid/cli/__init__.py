"""The ``losavoid`` command line: ``cli/app.py`` holds the app (``losavoid.cli.app:app``), and
each command group is one module here with a ``register(app)`` function. Nothing outside this
package imports it."""
