"""Method ``cbf``: a control-barrier-function safety filter on the follower's commands.

Senses each seen obstacle's relative position and velocity. The standard
look-ahead-point formulation for the unicycle: the point
``p = (x, y) + l (cos psi, sin psi)`` a distance ``l`` ahead moves as
``p' = M(psi) u`` with ``u = (v, w)`` and
``M = [[cos psi, -l sin psi], [sin psi, l cos psi]]``, which is invertible, so
a barrier on ``p`` is relative degree one. Per seen obstacle ``o`` (centre
``p_o``, velocity ``v_o``, radius ``r_o``)::

    h   = |p - p_o|^2 - D^2,        D = r_o + safety_distance + margin + l
    h'  = 2 (p - p_o) . (M u - v_o) >= -alpha h

keeps ``p`` outside the disc of radius ``D``, hence the robot's centre at least
``safety_distance + margin`` from the surface. The filter picks the ``u``
closest to the follower's ``u_nom`` in ``(v - v_nom)^2 + turn_weight (w - w_nom)^2``
subject to those constraints:

* ``solver: closed-form`` (default): the one most violated constraint, whose
  solution is the weighted projection of ``u_nom`` onto its half-plane; the
  harness then clips to the limits (which may break the constraint when a
  limit binds: a QP with the box would not);
* ``solver: osqp``: the quadratic program with every seen obstacle's
  constraint and the speed and turn-rate limits as bounds, solved by OSQP
  through ``qpsolvers`` (one QP per robot and step; slower). When the QP is
  infeasible the robot brakes to its minimum speed and keeps ``u_nom``'s turn.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from numba.extending import register_jitable
from pydantic import Field

from losavoid.methods import MethodParams, register_method


@register_method("cbf", senses="position+velocity", runs_in="harness")
class CbfParams(MethodParams):
    """Control-barrier-function safety filter (look-ahead point), closed form or OSQP."""

    method: Literal["cbf"] = "cbf"
    lookahead: Annotated[float, Field(gt=0.0, description="look-ahead distance l, m")] = 0.2
    alpha: Annotated[
        float,
        Field(gt=0.0, le=1000.0, description="class-K gain, 1/s (past 1000 the QP is ill-posed)"),
    ] = 0.5
    margin: Annotated[float, Field(ge=0.0, description="clearance beyond dsf, m")] = 0.1
    turn_weight: Annotated[float, Field(gt=0.0, description="cost weight of w, (m/rad)^2")] = 0.1
    solver: Literal["closed-form", "osqp"] = "closed-form"

    def controller(self, setup):
        """The QP form's controller (``solver: osqp``); the closed form is a compiled step
        (:meth:`compiled`, run by ``baselines.make_controller`` and the harness's kernel)."""
        if self.solver != "osqp":
            raise ValueError("cbf closed form: a compiled step (baselines.make_controller)")
        return _Cbf(self, setup)

    def compiled(self) -> np.ndarray | None:
        """The closed form's parameters ``(lookahead, alpha, margin, turn_weight)``; None for
        ``solver: osqp`` (a Python callback in the harness)."""
        if self.solver != "closed-form":
            return None
        return np.array([self.lookahead, self.alpha, self.margin, self.turn_weight])


@register_jitable(inline="always")
def barrier_row(c, s, la, rx, ry, ovx, ovy, radius, safety, margin, alpha):
    """One constraint ``a0 v + a1 w >= b``: returns ``(a0, a1, b, h)``; scalars or arrays.

    ``(c, s)`` the heading's cosine and sine, ``la`` the look-ahead (m), ``(rx, ry)`` the
    obstacle's centre relative to the robot (m), ``(ovx, ovy)`` its velocity (m/s).
    """
    # look-ahead point relative to the obstacle centre: p - p_o = l e - rel
    qx, qy = la * c - rx, la * s - ry
    D = radius + (safety + margin) + la
    h = (qx * qx + qy * qy) - D * D
    # a = 2 M^T q, M = [[c, -l s], [s, l c]]
    a0 = 2.0 * (c * qx + s * qy)
    a1 = 2.0 * la * (-s * qx + c * qy)
    b = 2.0 * (qx * ovx + qy * ovy) - alpha * h
    return a0, a1, b, h


def barrier_rows(obs, p: CbfParams, safety):
    """Constraint rows ``a . u >= b`` per obstacle: ``a`` (B, M, 2), ``b`` (B, M), and ``h``."""
    c, s = np.cos(obs.heading)[:, None], np.sin(obs.heading)[:, None]
    a0, a1, b, h = barrier_row(
        c, s, p.lookahead, obs.rel_pos[..., 0], obs.rel_pos[..., 1], obs.obs_vel[..., 0],
        obs.obs_vel[..., 1], obs.radius, safety[:, None], p.margin, p.alpha,
    )  # fmt: skip
    return np.stack([a0, a1], axis=-1), b, h


@register_jitable
def cbf_command(cp, heading, v_nom, w_nom, rx, ry, ovx, ovy, radius, visible, safety):
    """One robot's ``(speed, turn rate, active)`` by the closed form; the harness's compiled
    step. ``cp`` the record of :meth:`CbfParams.compiled` (``lookahead, alpha, margin,
    turn_weight``); ``rx .. visible`` (M,) each obstacle's relative position (m), velocity
    (m/s), radius (m) and whether it is seen; ``safety`` dsf (m). Every constraint met: the
    follower's commands, off; else the projection on the most violated one.
    """
    la, alpha, margin, turn_weight = cp[0], cp[1], cp[2], cp[3]
    c, s = np.cos(heading), np.sin(heading)
    worst, j_a0, j_a1 = np.inf, 0.0, 0.0
    for j in range(visible.shape[0]):
        if visible[j]:
            a0, a1, b, _h = barrier_row(
                c, s, la, rx[j], ry[j], ovx[j], ovy[j], radius[j], safety, margin, alpha
            )
            slack = (a0 * v_nom + a1 * w_nom) - b  # >= 0: constraint met
            if slack < worst:
                worst, j_a0, j_a1 = slack, a0, a1
    if not worst < 0.0:
        return v_nom, w_nom, False
    w_inv = 1.0 / turn_weight
    denom = j_a0 * j_a0 * 1.0 + j_a1 * j_a1 * w_inv
    lam = -worst / max(denom, 1e-12) if denom > 1e-12 else 0.0
    return v_nom + lam * j_a0 * 1.0, w_nom + lam * j_a1 * w_inv, True


class _Cbf:
    def __init__(self, p: CbfParams, setup):
        self.p, self.setup = p, setup
        if p.solver == "osqp":
            import qpsolvers  # only when the QP form is used
            import scipy.sparse

            if "osqp" not in qpsolvers.available_solvers:
                raise RuntimeError("cbf solver osqp: qpsolvers does not find OSQP (pip osqp)")
            self.solve_qp, self.csc = qpsolvers.solve_qp, scipy.sparse.csc_matrix

    def step(self, obs):
        s, p = self.setup, self.p
        a, b, _h = barrier_rows(obs, p, s.safety)
        u_nom = np.stack([obs.speed_nominal, obs.turn_nominal], axis=-1)
        slack = np.sum(a * u_nom[:, None, :], axis=-1) - b  # >= 0: constraint met
        slack = np.where(obs.visible, slack, np.inf)
        active = np.any(slack < 0.0, axis=1)
        return self._qp(obs, a, b, u_nom, active)

    def _qp(self, obs, a, b, u_nom, active):
        s, p = self.setup, self.p
        u = u_nom.copy()
        import warnings

        P = np.diag([2.0, 2.0 * p.turn_weight])
        P_sparse = self.csc(P)
        for i in np.flatnonzero(active):
            seen = obs.visible[i]
            q = -P @ u_nom[i]
            lb = np.array([s.speed_min[i], -s.turn_limit[i]])
            ub = np.array([s.speed_max[i], s.turn_limit[i]])
            with warnings.catch_warnings():  # an infeasible QP is handled below
                warnings.simplefilter("ignore")
                sol = self.solve_qp(
                    P_sparse, q, G=self.csc(-a[i, seen]), h=-b[i, seen], lb=lb, ub=ub,
                    solver="osqp", eps_abs=1e-6, eps_rel=1e-6, polish=True, verbose=False,
                )  # fmt: skip
            u[i] = sol if sol is not None else (s.speed_min[i], u_nom[i, 1])
        return u[:, 0], u[:, 1], active
