"""What the reachability certificate says for each LOS method, from its per-entry output.

The certificate (``losavoid.certify.reach``) bounds, for every entry angle
``eta`` at which an obstacle is detected at ``d = R``, the worst-case minimum
separation of the thesis's law (obstacle on the left) while avoidance stays on
for ``d <= R``. Each method's certified all-entry obstacle speed is the
largest ``Vo_max`` whose entry guarantee is ``>= dsf`` on the entries that
method can see:

* ``los``: every entry ``eta`` in ``[-pi, pi)``;
* ``los-side``: the side is latched at detection, so the encounter is the
  left law or its mirror image (reflect the plane: ``eta_R`` becomes
  ``-eta_L``, and the model is symmetric). The side follows the LOS rate, not
  ``eta``, so any entry is possible: the same set as ``los``, the same speed;
* ``los-near``: the chosen side has ``|eta| <= pi/2`` at entry (and its mirror
  image is again an entry with ``|eta| <= pi/2``), so only those entries must be
  certified: a superset of ``los``'s speed;
* ``los-size``: with the obstacle's true diameter equal to the assumed one and
  an exact size reading, it switches on at ``d = R`` exactly: ``los``'s
  certificate. A smaller obstacle is detected later, which is the certificate
  of the spec with that smaller detection radius (not computed here);
* ``los-ahead``: not covered: it releases avoidance inside ``R`` once the
  obstacle is abeam, which the model (avoidance on for all ``d <= R``) does not
  describe.

Bisection over ``Vo_max`` is valid for a subset of entries too: a larger speed
enlarges every enclosure, so no entry's certified value can increase.
"""

from __future__ import annotations

import math

import numpy as np

from losavoid.certify import reach as reach_mod
from losavoid.certify.spec import CertifySpec


def _coverage() -> dict[str, str]:
    """What the certificate covers for each LOS method (its registration's ``certify``)."""
    from losavoid.laws.los_family import LOS_UNIT
    from losavoid.methods import get_method, method_names

    los = [n for n in method_names() if get_method(n).unit is LOS_UNIT]
    los.sort(key=lambda n: get_method(n).certify.startswith("not covered"))  # covered first
    return {n: get_method(n).certify for n in los}


COVERAGE = _coverage()


def near_entries(eta_edges: np.ndarray) -> np.ndarray:
    """Entry cells that meet ``|eta| <= pi/2`` (every cell los-near can enter in)."""
    lo, hi = eta_edges[:-1], eta_edges[1:]
    return (hi >= -math.pi / 2) & (lo <= math.pi / 2)


def _safe_on(res: reach_mod.ReachResult, cells: np.ndarray | None) -> bool:
    ok = res.entry_value >= res.safety_distance
    return bool(np.all(ok if cells is None else ok[cells]))


def max_speed_on_entries(
    spec: CertifySpec,
    gain: float,
    near_only: bool,
    n_d: int,
    n_eta: int,
    hi: float,
    tol: float = 1e-3,
    lo: float = 0.0,
) -> float:
    """Largest ``Vo_max`` (m/s, within ``tol``) certified on every entry, or on ``|eta| <= pi/2``.

    ``lo`` is a speed already known to be certified (0: checked here).
    """

    def ok(vo: float) -> bool:
        res = reach_mod.solve(spec, gain, vo, n_d, n_eta)
        return _safe_on(res, near_entries(res.eta_edges) if near_only else None)

    if lo == 0.0 and not ok(0.0):
        return 0.0
    if ok(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def variant_certificates(
    spec: CertifySpec, gain: float, all_entry_speed: float | None = None, tol: float = 1e-3
) -> list[dict]:
    """One row per LOS method: what its certificate covers and its all-entry speed (m/s).

    ``all_entry_speed``: ``los``'s certified speed if already computed (by
    ``losavoid certify --reach``, on the same grid); the search is bounded by
    the robot's minimum speed, as there.
    """
    n_d, n_eta = spec.reach.n_d, spec.reach.n_eta
    hi = spec.robot.speed_min
    all_entries = (
        all_entry_speed
        if all_entry_speed is not None
        else max_speed_on_entries(spec, gain, False, n_d, n_eta, hi, tol)
    )
    near = max_speed_on_entries(spec, gain, True, n_d, n_eta, hi, tol, lo=all_entries)
    speeds = {
        "los": all_entries,
        "los-side": all_entries,
        "los-near": near,
        "los-size": all_entries,
        "los-ahead": None,
    }
    return [
        {"method": m, "covers": COVERAGE[m], "max_obstacle_speed": speeds[m], "gain": gain}
        for m in COVERAGE
    ]


__all__ = ["COVERAGE", "max_speed_on_entries", "near_entries", "variant_certificates"]
