"""Worlds of many robots and many obstacles (docs/swarm.md).

``spec`` (the world file's schema), ``layout`` (patterns -> starts and goals),
``grid`` (the uniform-grid neighbour search), ``kernel`` (the compiled world loop
for the line-of-sight methods, on ``sim.world``'s step), ``world`` (arrays from a
spec and one run), ``orca`` and ``barrier`` (the multi-agent baselines on the same
world step), ``compare`` (methods x worlds x seeds, with intervals) and
``commands`` (``losavoid swarm``).
"""
