"""A world's pattern as arrays: start poses, goals, waypoints and the walls it adds.

:func:`layout` is a pure function of the world and a seed (``numpy.random.SeedSequence``):
the jitter of starts and goals and the random pattern's draws come from it, so a
trial is the same whatever runs beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from losavoid.swarm.spec import World


@dataclass(frozen=True)
class Layout:
    """Where every robot starts and goes (m, rad), and the pattern's walls (W, 4)."""

    start: np.ndarray  # (N, 3) x, y, heading
    goal: np.ndarray  # (N, 2)
    waypoints: list[np.ndarray]  # per robot: (K, 2) points between start and goal
    walls: np.ndarray  # (W, 4) the world's walls and the pattern's
    group: np.ndarray  # (N,) int: flow / side / 0

    @property
    def n(self) -> int:
        return len(self.start)


def _disc(rng: np.random.Generator, n: int, r: float) -> np.ndarray:
    """``n`` uniform points in a disc of radius ``r`` (m), (n, 2)."""
    if r == 0.0:
        return np.zeros((n, 2))
    a = rng.uniform(0.0, 2 * np.pi, n)
    rho = r * np.sqrt(rng.uniform(0.0, 1.0, n))
    return np.column_stack([rho * np.cos(a), rho * np.sin(a)])


def _jittered_grid(rng: np.random.Generator, n: int, side: float) -> np.ndarray:
    """``n`` points, one per cell of a square grid over ``[-side/2, side/2]^2``, jittered."""
    k = math.ceil(math.sqrt(n))
    h = side / k
    cells = rng.permutation(k * k)[:n]
    cx, cy = cells % k, cells // k
    u = rng.uniform(0.25, 0.75, (n, 2))
    return np.column_stack([(cx + u[:, 0]) * h - side / 2, (cy + u[:, 1]) * h - side / 2])


def _block(n: int, lanes: int, spacing: float) -> np.ndarray:
    """Offsets (along, across) of ``n`` robots ``lanes`` abreast, ``spacing`` apart, (n, 2)."""
    i = np.arange(n)
    row, lane = i // lanes, i % lanes
    return np.column_stack([-row * spacing, (lane - (lanes - 1) / 2) * spacing])


def layout(world: World, seed: int | np.random.SeedSequence = 0) -> Layout:
    """Starts, goals and walls of ``world``'s pattern for trial ``seed``."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    rng = np.random.default_rng(ss)
    p = world.robots.pattern
    walls = [tuple(w) for w in world.walls]
    if p.kind == "circle_swap":
        a = 2 * np.pi * np.arange(p.n) / p.n
        c = np.array([p.center.x, p.center.y])
        xy = c + p.radius * np.column_stack([np.cos(a), np.sin(a)])
        goal = c - (xy - c)
        group = np.zeros(p.n, int)
    elif p.kind == "crossing":
        blocks, goals, groups = [], [], []
        off = _block(p.n_per_flow, p.lanes, p.spacing)
        c = np.array([p.center.x, p.center.y])
        for f in range(p.flows):
            th = p.spread * f / p.flows
            u, v = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
            start = c - p.distance * u + off[:, :1] * u + off[:, 1:] * v
            blocks.append(start)
            goals.append(start + 2 * p.distance * u)
            groups.append(np.full(p.n_per_flow, f))
        xy, goal, group = np.vstack(blocks), np.vstack(goals), np.concatenate(groups)
    elif p.kind == "corridor":
        lanes = max(1, int((p.width - 2 * world.robots.radius) // p.spacing))
        off = _block(p.n_per_side, lanes, p.spacing)
        # rows from each end inwards; each robot goes to its mirror image at the other end
        left = np.column_stack([-p.length / 2 + 0.5 - off[:, 0], off[:, 1]])
        right = left * np.array([-1.0, 1.0])
        xy = np.vstack([left, right])
        goal = xy * np.array([-1.0, 1.0])
        group = np.concatenate([np.zeros(p.n_per_side, int), np.ones(p.n_per_side, int)])
        half, end = p.width / 2, p.length / 2
        walls += [(-end, -half, end, -half), (-end, half, end, half)]
    elif p.kind == "random":
        side = math.sqrt(p.n / p.density)
        xy = _jittered_grid(rng, p.n, side)
        goal = _jittered_grid(rng, p.n, side)
        group = np.zeros(p.n, int)
    else:  # list
        xy = np.array([(r.start.x, r.start.y) for r in p.robots], float)
        goal = np.array([r.goal for r in p.robots], float)
        group = np.zeros(len(p.robots), int)
    n = len(xy)
    j = world.robots.jitter
    if j > 0.0 and p.kind != "list":
        xy = xy + _disc(rng, n, j)
        goal = goal + _disc(rng, n, j)
    if p.kind == "list":
        heading = np.array([r.start.heading for r in p.robots], float)
        wps = [np.asarray(r.waypoints, float).reshape(-1, 2) for r in p.robots]
    else:
        first = goal - xy
        heading = np.arctan2(first[:, 1], first[:, 0])
        wps = [np.zeros((0, 2)) for _ in range(n)]
    start = np.column_stack([xy, heading])
    return Layout(start, goal, wps, np.asarray(walls, float).reshape(-1, 4), group)


__all__ = ["Layout", "layout"]
