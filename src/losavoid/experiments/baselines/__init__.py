"""Position-based baselines for the encounter benchmark, stepped by ``baselines.harness``.

One module per method (``none``, ``orca``, ``vo``, ``cbf``, ``apf``), each a
parameter model registered with ``losavoid.methods.register_method`` whose
``controller(setup)`` builds the per-batch controller. Heavy libraries (pyrvo,
qpsolvers) are imported there, when a trial is set up, not at import.
"""

from __future__ import annotations


def make_controller(params, setup):
    """The controller of a harness method for one batch (``params.controller(setup)``)."""
    return params.controller(setup)
