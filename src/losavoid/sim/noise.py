"""Counter-based random numbers for the batched engine.

Each trial owns a 64-bit key (from ``numpy.random.SeedSequence``); the draw for
(trial, step, channel) is a pure function of (key, counter). A trial's noise
therefore does not depend on batch size, order, chunking or worker count
(docs/architecture.md, principle 4), and no generator state has to be carried per trial.

numpy offers keyed generators only as Python objects (one per trial), which
cannot be called element-wise inside a compiled kernel; this module is the
small piece that fills that gap: the SplitMix64 output function (Steele,
Lea & Flood 2014) over a Weyl sequence, and Box-Muller for Gaussians. The
functions are scalar numba-compatible arithmetic on ``np.uint64``.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numba.extending import register_jitable

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_NORMAL_SALT = np.uint64(0xD1B54A32D192ED03)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53
_TWO_PI = 2.0 * np.pi


@register_jitable
def mix64(z):
    """SplitMix64 finaliser: a bijective avalanche mix of one uint64."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@register_jitable
def uniform(key, counter):
    """A uniform draw in (0, 1) for (key, counter), both uint64."""
    h = mix64(key + (counter + np.uint64(1)) * _GOLDEN)
    return (float(h >> _S11) + 0.5) * _INV53


@register_jitable
def normal_pair(key, pair):
    """Two independent standard normal draws for (key, pair) by Box-Muller.

    They are the draws for counters ``2 pair`` and ``2 pair + 1`` of ``normal``;
    a loop that needs one draw per step calls this every other step.
    """
    k = key ^ _NORMAL_SALT  # a key space apart from uniform()'s
    c2 = pair * np.uint64(2)
    u1 = uniform(k, c2)
    u2 = uniform(k, c2 + np.uint64(1))
    r = np.sqrt(-2.0 * np.log(u1))
    a = _TWO_PI * u2
    return r * np.cos(a), r * np.sin(a)


# ``normal_reused``'s cache before any pair is drawn: (pair, z0, z1), no pair has this index
NO_PAIR = (np.uint64(2**64 - 1), 0.0, 0.0)


@register_jitable(inline="always")
def normal_reused(key, counter, cache):
    """``normal(key, counter)`` (``counter`` uint64), reusing the last pair drawn.

    ``cache`` is ``(pair, z0, z1)``: the last ``normal_pair`` drawn and its index
    (:data:`NO_PAIR` at first). A loop whose counters run up one by one draws each
    pair once. Returns ``(z, cache)``.
    """
    pair = counter >> np.uint64(1)
    if pair != cache[0]:
        z0, z1 = normal_pair(key, pair)
        cache = (pair, z0, z1)
    return (cache[2] if counter & np.uint64(1) else cache[1]), cache


@register_jitable
def normal(key, counter):
    """The standard normal draw for (key, counter): one of ``normal_pair``'s two."""
    z0, z1 = normal_pair(key, counter // np.uint64(2))
    return z1 if counter % np.uint64(2) else z0


def trial_keys(
    seeds: int | np.random.SeedSequence | Iterable | np.ndarray | None, n: int
) -> np.ndarray:
    """Noise keys (uint64, shape (n,)) for n trials.

    ``seeds`` may be: a ``np.ndarray`` of dtype uint64 (used as raw keys); one
    int or ``SeedSequence`` (trial i gets ``SeedSequence(seed).spawn`` child i);
    or a sequence of n ints / ``SeedSequence`` objects (one per trial, each
    turned into a key with ``generate_state(1, np.uint64)``). ``None`` means 0.
    """
    if isinstance(seeds, np.ndarray) and seeds.dtype == np.uint64:
        if seeds.shape != (n,):
            raise ValueError(f"seeds: expected {n} uint64 keys, got shape {seeds.shape}")
        return seeds
    if seeds is None:
        seeds = 0
    if isinstance(seeds, int | np.integer | np.random.SeedSequence):
        root = (
            seeds
            if isinstance(seeds, np.random.SeedSequence)
            else np.random.SeedSequence(int(seeds))
        )
        if n == 1:
            return root.generate_state(1, np.uint64)
        seeds = root.spawn(n)
    seeds = list(seeds)
    if len(seeds) != n:
        raise ValueError(f"seeds: expected {n} seeds, one per scenario, got {len(seeds)}")
    out = np.empty(n, dtype=np.uint64)
    for i, s in enumerate(seeds):
        ss = s if isinstance(s, np.random.SeedSequence) else np.random.SeedSequence(int(s))
        out[i] = ss.generate_state(1, np.uint64)[0]
    return out
