"""Position-based baselines for the encounter benchmark, stepped by ``baselines.harness``.

One module per method (``none``, ``orca``, ``vo``, ``cbf``, ``apf``), each a
parameter model registered with ``losavoid.methods.register_method``. A method
with a compiled step (``none``, ``apf``, ``vo``, ``cbf`` in closed form) gives its
parameters with ``compiled()`` and its step as a compiled function, chosen in
``harness_kernel``; the others' ``controller(setup)`` builds a per-batch Python
controller. Heavy libraries (pyrvo, qpsolvers) are imported there, when a trial
is set up, not at import.
"""

from __future__ import annotations


def make_controller(params, setup):
    """The controller of a harness method for one batch: its compiled step, stepped for every
    trial (``harness_kernel.CompiledController``), else ``params.controller(setup)``."""
    from losavoid.experiments.baselines.harness_kernel import CompiledController, compiled_form

    form = compiled_form(params)
    return CompiledController(form, setup) if form is not None else params.controller(setup)
