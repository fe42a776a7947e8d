"""A certify spec resolved once into what the reachability solver needs.

:class:`ReachProblem` holds the gain k (1/s), the obstacle speed bound Vo_max (m/s), the
cells (``d_edges`` in m from ``d_min`` to R, ``eta_edges`` in rad from -pi to pi), the
abstraction steps and the face-lifting sub-step (s). It is made once from a spec with
:meth:`ReachProblem.resolve`, where every default is taken (the law's gain, the spec's
``obstacle.speed_max``, its ``reach`` grid and step), and changed with :meth:`with_speed`
and :meth:`with_edges` as the searches go; the solver (``losavoid.certify.reach``) takes it
whole instead of a spec and a dozen parameters. :meth:`ReachProblem.model` is the compiled
kernels' :class:`~losavoid.certify.enclosure.ReachModel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from losavoid.certify.enclosure import ReachModel
from losavoid.certify.spec import CertifySpec

DEFAULT_STEP = 0.2  # s, abstraction step on grids coarser than FINE_ETA cells in eta
DEFAULT_SUBSTEP = 0.025  # s, face-lifting sub-step there
FINE_STEP = 0.15  # s, from FINE_ETA cells (400 x 720: certified 0.0344 against 0.0336 m/s
FINE_SUBSTEP = 0.0125  # s  with 0.2 s / 25 ms; 0.2 s / 6.25 ms also 0.0344, 1.7x slower)
FINE_ETA = 720


def default_step(n_eta: int) -> tuple[float, float]:
    """(abstraction step, sub-step) in s for a grid: short steps pay once cells are small."""
    if n_eta >= FINE_ETA:
        return FINE_STEP, FINE_SUBSTEP
    return DEFAULT_STEP, DEFAULT_SUBSTEP


def default_d_min(spec: CertifySpec) -> float:
    """Lowest d of the grid (m): a quarter of dsf unless the spec says otherwise."""
    return spec.reach.d_min if spec.reach.d_min is not None else 0.25 * spec.safety_distance


def model_record(
    spec: CertifySpec,
    gain: float,
    obstacle_speed: float,
    d_floor: float = 0.0,
    substep: float = 0.025,
    wrap_guard: bool = True,
) -> ReachModel:
    """The kernels' :class:`ReachModel` for this spec, gain k (1/s) and obstacle speed (m/s)."""
    r = spec.robot
    return ReachModel(
        gain=float(gain),
        tracking=r.tracking_turn_rate_bound,
        turn_error=r.turn_rate_error,
        turn_limit=r.turn_rate_limit,
        speed_min=r.speed_min,
        speed_max=r.speed_max,
        obstacle_speed=float(obstacle_speed),
        radius=spec.detection_radius,
        d_floor=float(d_floor),
        substep=float(substep),
        wrap_guard=bool(wrap_guard),
    )


def _check_edges(edges: np.ndarray, lo: float, hi: float, name: str) -> None:
    """Raise ValueError unless ``edges`` increase strictly from ``lo`` to ``hi``."""
    ok = edges.ndim == 1 and len(edges) >= 3 and np.all(np.diff(edges) > 0.0)
    if not ok or not (math.isclose(edges[0], lo) and math.isclose(edges[-1], hi)):
        raise ValueError(f"{name}: edges must increase strictly from {lo:.6g} to {hi:.6g}")


@dataclass(frozen=True, eq=False)
class ReachProblem:
    """One solve's inputs, every default resolved (module docstring). Units: SI, radians."""

    spec: CertifySpec
    gain: float  # k, 1/s
    obstacle_speed: float  # Vo_max, m/s
    d_edges: np.ndarray  # m, d_min .. R
    eta_edges: np.ndarray  # rad, -pi .. pi
    step: float  # s, the abstraction step reported (the first of ``steps``)
    steps: tuple[float, ...]  # s, abstraction steps; each cell takes the best
    substep: float  # s, face-lifting sub-step
    wrap_guard: bool = True

    @classmethod
    def resolve(
        cls,
        spec: CertifySpec,
        gain: float | None = None,
        obstacle_speed: float | None = None,
        n_d: int | None = None,
        n_eta: int | None = None,
        step: float | None = None,
        substep: float | None = None,
        steps=None,
        edges: tuple[np.ndarray, np.ndarray] | None = None,
        wrap_guard: bool = True,
    ) -> ReachProblem:
        """The problem of ``spec`` with these overrides (None: the spec's or the default).

        ``gain``: the law's; ``obstacle_speed``: ``obstacle.speed_max``; the cells: ``edges``
        (d_edges m, eta_edges rad: any increasing edges from ``d_min`` to R and from -pi to
        pi) or ``n_d`` x ``n_eta`` uniform cells (default the spec's ``reach`` grid); ``step``
        and ``substep`` (s): the spec's ``reach.step``, else :func:`default_step` of the grid.
        """
        gain, speed = spec.gain_or(gain), spec.obstacle_speed_or(obstacle_speed)
        d_min, R = default_d_min(spec), spec.detection_radius
        if edges is not None:
            d_edges, eta_edges = (np.asarray(e, float) for e in edges)
            _check_edges(d_edges, d_min, R, "d_edges")
            _check_edges(eta_edges, -math.pi, math.pi, "eta_edges")
        else:
            d_edges = np.linspace(d_min, R, (n_d or spec.reach.n_d) + 1)
            eta_edges = np.linspace(-math.pi, math.pi, (n_eta or spec.reach.n_eta) + 1)
        auto_step, auto_substep = default_step(len(eta_edges) - 1)
        if step is None:
            step = spec.reach.step if spec.reach.step is not None else auto_step
        return cls(
            spec=spec,
            gain=float(gain),
            obstacle_speed=float(speed),
            d_edges=d_edges,
            eta_edges=eta_edges,
            step=float(step),
            steps=(float(step),) if steps is None else tuple(float(s) for s in steps),
            substep=float(auto_substep if substep is None else substep),
            wrap_guard=bool(wrap_guard),
        )

    @property
    def d_min(self) -> float:
        """Lowest d of the cells (m)."""
        return float(self.d_edges[0])

    @property
    def shape(self) -> tuple[int, int]:
        """(cells along d, cells along eta)."""
        return len(self.d_edges) - 1, len(self.eta_edges) - 1

    def with_speed(self, obstacle_speed: float) -> ReachProblem:
        """The same problem against obstacles up to ``obstacle_speed`` (m/s)."""
        return replace(self, obstacle_speed=float(obstacle_speed))

    def with_edges(self, d_edges: np.ndarray, eta_edges: np.ndarray) -> ReachProblem:
        """The same problem on other cells (same step and sub-step), edges checked."""
        d_edges, eta_edges = np.asarray(d_edges, float), np.asarray(eta_edges, float)
        _check_edges(d_edges, default_d_min(self.spec), self.spec.detection_radius, "d_edges")
        _check_edges(eta_edges, -math.pi, math.pi, "eta_edges")
        return replace(self, d_edges=d_edges, eta_edges=eta_edges)

    def model(self) -> ReachModel:
        """The compiled kernels' record of this problem."""
        return model_record(
            self.spec, self.gain, self.obstacle_speed, self.d_min, self.substep, self.wrap_guard
        )
