"""``losavoid certify``'s verdict in words: what is certified, for which obstacles, what is not.

The verdict comes first in the command's output, before the tables. It reads the JSON-ready
result of :func:`losavoid.certify.run.run_certify` and says, in a few lines:

* what the **reachability certificate** (sound, when ``--reach`` ran) guarantees: the largest
  obstacle speed for which every entry angle keeps the safety distance (the barrier curve's
  and the cell abstraction's, each named), static obstacles only, or nothing; and, at the
  spec's own obstacle speed, which entry angles are safe (entries with ``eta`` in ``[-pi, 0]``
  move away from the obstacle, ``d' = -Vr sin(eta) >= 0``: safe without any avoidance, so they
  are labelled as such);
* what the **thesis's theorem** (as printed and corrected) admits, which is never a proof: its
  remainder bound is false (docs/theory.md, gap 1);
* what neither covers (:data:`NOT_COVERED`);
* when nothing is certified, the parameter changes that certify something, from
  :func:`suggest_changes` (a small search of reachability solves, computed, not guessed).
"""

from __future__ import annotations

from losavoid.certify.spec import CertifySpec

NOT_COVERED = (
    "bearing noise and sensor delay (the model reads the exact eta), avoidance that switches off "
    "inside the detection radius (release_radius, trigger range_ahead), several obstacles at once"
)

SUGGEST_GRID = (100, 180)  # cells of the suggestion search's solves (sound; coarser than 400 x 720)


def _speed(v: float) -> str:
    return f"{v:.4g} m/s" + (f" ({1000 * v:.3g} mm/s)" if 0 < v < 0.1 else "")


def _moving_away_only(intervals: list) -> bool:
    """True when every safe entry interval lies in [-pi, 0]: entries already moving away."""
    return bool(intervals) and all(b <= 1e-9 for _, b in intervals)


def reach_lines(reach: dict, spec: CertifySpec) -> list[str]:
    """The reachability certificate's verdict (sound)."""
    dsf = spec.safety_distance
    v_all = reach["max_speed_all_entries_safe"]
    v_cells = reach["max_speed_cell_abstraction"]
    v_barrier = reach["barrier"]["max_speed"] if reach["barrier"]["verified"] else None
    static = reach.get("static_certified", v_all > 0)
    out = []
    if v_all > 0:
        which = (
            f"the barrier curve; the cell abstraction alone: {_speed(v_cells)}"
            if v_barrier is not None and v_barrier >= v_cells
            else "the cell abstraction"
        )
        out.append(
            f"CERTIFIED (reachability, sound): every entry angle keeps separation >= {dsf:g} m "
            f"against any obstacle motion up to {_speed(v_all)} ({which}), static obstacles "
            "included."
        )
    elif static:
        out.append(
            f"CERTIFIED (reachability, sound): static obstacles only: every entry angle keeps "
            f"separation >= {dsf:g} m when the obstacle stands still; no moving obstacle is "
            "certified."
        )
    else:
        out.append(
            "NOT CERTIFIED (reachability): not even a static obstacle is certified for every "
            "entry angle."
        )
    vo = reach["obstacle_speed"]
    iv = reach["safe_entry_intervals"]
    if not reach["all_entries_safe"]:
        if not iv:
            out.append(f"At this spec's obstacle speed {_speed(vo)}: no entry angle is certified.")
        else:
            parts = ", ".join(f"[{a:.3f}, {b:.3f}]" for a, b in iv)
            note = (
                " (only entries moving away from the obstacle, d' >= 0: safe without avoiding; "
                "no approach is certified)"
                if _moving_away_only(iv)
                else ""
            )
            out.append(
                f"At this spec's obstacle speed {_speed(vo)}: entry angles eta0 in {parts} rad "
                f"are certified{note}."
            )
    return out


def theorem_lines(result: dict) -> list[str]:
    """The thesis's theorem, as printed and corrected, in one or two lines."""
    holds = result["holds"]
    conds = result["conditions"]
    if not (holds["as_printed"] or holds["corrected"]):
        failing = sorted({c for c, v in conds.items() for side in v.values() if not side["holds"]})
        return [
            f"Theorem (thesis, printed and corrected): does not hold (conditions "
            f"{', '.join(failing)} fail): it admits no obstacle, static ones included."
        ]
    out = []
    for v in ("corrected", "as_printed"):
        if holds[v]:
            rng = conds["2.18"][v]["eta0_range"]
            entries = (
                f"entry angles eta0 in [{rng[0]:.3g}, {rng[1]:.3g}] rad"
                if None not in rng
                else "no entry angle"
            )
            out.append(
                f"Theorem ({v.replace('_', ' ')}): holds for obstacles up to "
                f"{_speed(result['vo_max_certified'][v])} and {entries}; not a proof (its "
                "remainder bound is false, gap 1 below)."
            )
            break
    return out


def verdict_lines(result: dict, spec: CertifySpec) -> list[str]:
    """The whole verdict: reachability (if run), theorem, what is not covered, suggestions."""
    out: list[str] = []
    if "speed_floor" in result:
        out.append(result["speed_floor"])
    if "reach" in result:
        out += reach_lines(result["reach"], spec)
    else:
        out.append("Reachability not run: add --reach for the sound certificate.")
    out += theorem_lines(result)
    reach_design = result.get("design", {}).get("reach")
    if reach_design is not None:
        gains = reach_design["details"]["scan_gains"]
        span = f"[{gains[0]:.3g}, {gains[-1]:.3g}] 1/s"
        if reach_design["law"] is None:
            out.append(f"Design: no gain in {span} certifies even a static obstacle.")
        else:
            out.append(
                f"Design (reachability, gains in {span}): k = {reach_design['law']['gain']:.4g} "
                f"1/s certifies every entry angle for obstacles up to "
                f"{_speed(reach_design['value'])}."
            )
    out.append(f"Not covered by any certificate here: {NOT_COVERED}.")
    for s in result.get("suggestions", []):
        if s["change"] == "no change":
            out.append(
                f"As given, the reachability certificate (--reach) certifies {s['certifies']}."
            )
        else:
            out.append(f"To certify something: {s['change']}: {s['certifies']}.")
    if result.get("suggestions") == []:
        out.append(
            "To certify something: no change of the follower's turn-rate bound and the gain "
            "that the search tried certifies even a static obstacle."
        )
    return out


def certifies_nothing(result: dict) -> bool:
    """True when neither the theorem nor the reachability certificate (if run) certifies."""
    theorem_ok = result["holds"]["as_printed"] or result["holds"]["corrected"]
    if "reach" in result:
        r = result["reach"]
        return not (r["max_speed_all_entries_safe"] > 0 or r.get("static_certified"))
    return not theorem_ok


def suggest_changes(
    spec: CertifySpec, gain: float, names: dict[str, str], grid: tuple[int, int] = SUGGEST_GRID
) -> list[dict]:
    """Parameter changes that certify something, found by reachability solves (sound).

    Tries the follower's turn-rate bound b at 1/2, 1/4, 1/10 and 0 of its value (and 0.1 rad/s),
    each with the gain as given and at 2 and 4 times it; keeps the first (smallest) change of b
    that certifies a static obstacle at every entry angle, then bisects the largest obstacle
    speed it certifies. ``names``: the user's names of ``b`` and ``k`` (a scenario's
    ``follower.turn_rate_limit``, ``avoidance.gain``; a spec's own keys). Returns at most two
    suggestions: ``{"change", "certifies", "b", "gain", "max_speed"}``.
    """
    from losavoid.certify import reach

    b0 = spec.robot.tracking_turn_rate_bound
    bs = sorted({b0, 0.5 * b0, 0.25 * b0, 0.1 * b0, min(0.1, b0), 0.0}, reverse=True)
    out: list[dict] = []
    for b in bs:
        for k in (gain, 2.0 * gain, 4.0 * gain):
            robot = spec.robot.model_copy(update={"tracking_turn_rate_bound": b})
            trial = spec.model_copy(update={"robot": robot})
            res = reach.solve(trial, k, 0.0, grid[0], grid[1], refine=0)
            if not res.all_entries_safe:
                continue
            vo, _ = reach.max_safe_obstacle_speed(
                trial, k, grid[0], grid[1], hi=spec.robot.speed_min, tol=5e-4
            )
            parts = []
            if b != b0:
                parts.append(f"{names['b']} {b0:g} -> {b:.3g} rad/s")
            if k != gain:
                parts.append(f"{names['k']} {gain:.4g} -> {k:.4g} 1/s")
            moving = f"and obstacles up to {_speed(vo)}" if vo > 0 else "(no moving obstacle)"
            out.append(
                {
                    "change": ", ".join(parts) or "no change",
                    "certifies": f"static obstacles {moving} at every entry angle "
                    f"(reachability, {grid[0]} x {grid[1]} cells)",
                    "b": b,
                    "gain": k,
                    "max_speed": vo,
                }
            )
            break
        if len(out) >= 2 or (out and out[-1]["max_speed"] > 0):
            break
    return out
