"""Per-trial seeds for sweeps, many at once: numpy's SeedSequence, vectorised over trials.

Trial ``i`` of a sweep with root seed ``r`` is seeded by
``SeedSequence(r, spawn_key=(i,))``: its engine key is
``generate_state(1, uint64)[0]`` and its parameter draws come from
``default_rng`` of it (docs/architecture.md, principle 4). Made one by one, that costs
about 80 us per trial in numpy (the SeedSequence, its state, a PCG64), more
than the engine needs to simulate a trial. This module computes exactly the
same numbers for a whole chunk at once: SeedSequence's entropy mixing and
``generate_state`` (O'Neill's ``seed_seq_fe`` as numpy implements it) are
plain uint32 arithmetic, done here on arrays, and ``default_rng``'s PCG64
state is set from those words on one reusable generator.

Nothing is assumed silently: :func:`check_against_numpy` compares a sample of
trials with numpy's own objects, and the sweep falls back to numpy's objects
whenever the check fails (say a future numpy changed its algorithm).
"""

from __future__ import annotations

import numpy as np

POOL_SIZE = 4
INIT_A = np.uint32(0x43B0D7E5)
MULT_A = np.uint32(0x931E8875)
INIT_B = np.uint32(0x8B51F9DD)
MULT_B = np.uint32(0x58F38DED)
MIX_MULT_L = np.uint32(0xCA01F9DD)
MIX_MULT_R = np.uint32(0x4973F715)
XSHIFT = np.uint32(16)
PCG_MULT = 0x2360ED051FC65DA44385DF649FCCF645
MASK128 = (1 << 128) - 1


def _int_words(n: int) -> list[int]:
    """numpy's coercion of a non-negative int to little-endian uint32 words."""
    if n == 0:
        return [0]
    out = []
    while n > 0:
        out.append(n & 0xFFFFFFFF)
        n >>= 32
    return out


def _entropy_arrays(root: int, trials: np.ndarray) -> np.ndarray:
    """(n, L) uint32: SeedSequence's assembled entropy of (root, spawn_key=(trial,))."""
    run = _int_words(int(root))
    if len(run) < POOL_SIZE:
        run = run + [0] * (POOL_SIZE - len(run))
    trials = np.asarray(trials, dtype=np.uint64)
    lo = (trials & np.uint64(0xFFFFFFFF)).astype(np.uint32)
    hi = (trials >> np.uint64(32)).astype(np.uint32)
    if np.any(hi):
        raise ValueError("trial index >= 2**32: use numpy's SeedSequence")
    out = np.empty((len(trials), len(run) + 1), dtype=np.uint32)
    out[:, : len(run)] = np.asarray(run, dtype=np.uint32)
    out[:, len(run)] = lo
    return out


def _pools(entropy: np.ndarray) -> np.ndarray:
    """(n, POOL_SIZE) uint32 mixed pools (SeedSequence.mix_entropy, vectorised)."""
    n, length = entropy.shape
    pool = np.empty((n, POOL_SIZE), dtype=np.uint32)
    hash_const = INIT_A

    def hashmix(value):
        nonlocal hash_const
        value = value ^ hash_const
        hash_const = np.uint32(hash_const * MULT_A)
        value = value * hash_const
        return value ^ (value >> XSHIFT)

    def mix(x, y):
        r = MIX_MULT_L * x - MIX_MULT_R * y
        return r ^ (r >> XSHIFT)

    with np.errstate(over="ignore"):
        for i in range(POOL_SIZE):
            src = entropy[:, i] if i < length else np.zeros(n, dtype=np.uint32)
            pool[:, i] = hashmix(src)
        for i_src in range(POOL_SIZE):
            for i_dst in range(POOL_SIZE):
                if i_src != i_dst:
                    pool[:, i_dst] = mix(pool[:, i_dst], hashmix(pool[:, i_src]))
        for i_src in range(POOL_SIZE, length):
            for i_dst in range(POOL_SIZE):
                pool[:, i_dst] = mix(pool[:, i_dst], hashmix(entropy[:, i_src]))
    return pool


def trial_states(root: int, trials, n_words64: int) -> np.ndarray:
    """``SeedSequence(root, spawn_key=(t,)).generate_state(n_words64, uint64)`` for each t.

    Returns an (n, n_words64) uint64 array.
    """
    pool = _pools(_entropy_arrays(root, trials))
    n = pool.shape[0]
    words = np.empty((n, 2 * n_words64), dtype=np.uint32)
    hash_const = INIT_B
    with np.errstate(over="ignore"):
        for i in range(2 * n_words64):
            v = pool[:, i % POOL_SIZE] ^ hash_const
            hash_const = np.uint32(hash_const * MULT_B)
            v = v * hash_const
            words[:, i] = v ^ (v >> XSHIFT)
    w = words.astype(np.uint64)
    return w[:, 0::2] | (w[:, 1::2] << np.uint64(32))


def trial_keys(root: int, trials) -> np.ndarray:
    """The engine keys (uint64) of the given trials: ``generate_state(1, uint64)[0]``."""
    return trial_states(root, trials, 1)[:, 0]


class TrialGenerators:
    """``default_rng(SeedSequence(root, spawn_key=(t,)))`` for many t, on one reused PCG64."""

    def __init__(self, root: int, trials):
        self.trials = np.asarray(trials)
        self.states = trial_states(root, self.trials, 4)  # what PCG64 draws from its seed
        self._bitgen = np.random.PCG64(0)
        self._gen = np.random.Generator(self._bitgen)

    def __len__(self) -> int:
        return len(self.trials)

    def __getitem__(self, j: int) -> np.random.Generator:
        """Trial j's generator, freshly seeded (the same object each time: use it at once)."""
        s0, s1, i0, i1 = (int(v) for v in self.states[j])
        initstate = (s0 << 64) | s1
        inc = ((((i0 << 64) | i1) << 1) | 1) & MASK128
        state = (inc) & MASK128  # pcg: state = 0; step; += initstate; step
        state = (state + initstate) & MASK128
        state = (state * PCG_MULT + inc) & MASK128
        self._bitgen.state = {
            "bit_generator": "PCG64",
            "state": {"state": state, "inc": inc},
            "has_uint32": 0,
            "uinteger": 0,
        }
        return self._gen


_M64 = np.uint64(0xFFFFFFFFFFFFFFFF)
_M32 = np.uint64(0xFFFFFFFF)
_S32, _S63, _S58, _S11 = np.uint64(32), np.uint64(63), np.uint64(58), np.uint64(11)
_MULT_HI, _MULT_LO = np.uint64(PCG_MULT >> 64), np.uint64(PCG_MULT & 0xFFFFFFFFFFFFFFFF)


def _mulhi64(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The high 64 bits of the 128-bit products a * b (uint64 arrays), by 32-bit halves."""
    a0, a1, b0, b1 = a & _M32, a >> _S32, b & _M32, b >> _S32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _S32) + (p01 & _M32) + (p10 & _M32)
    return p11 + (p01 >> _S32) + (p10 >> _S32) + (mid >> _S32)


def _pcg_step(hi, lo, inc_hi, inc_lo):
    """PCG64's LCG step on 128-bit states (hi, lo): ``state * MULT + inc`` mod 2**128."""
    new_lo = lo * _MULT_LO
    new_hi = _mulhi64(lo, np.broadcast_to(_MULT_LO, lo.shape)) + lo * _MULT_HI + hi * _MULT_LO
    out_lo = new_lo + inc_lo
    carry = (out_lo < new_lo).astype(np.uint64)
    return new_hi + inc_hi + carry, out_lo


def uniform_doubles(states: np.ndarray, n_draws: int) -> np.ndarray:
    """(n, n_draws): the first ``n_draws`` ``random()`` doubles of each trial's generator.

    ``states`` are :func:`trial_states` (n, 4) words. PCG64 (XSL-RR, numpy's
    ``default_rng``) seeded as numpy seeds it, on arrays; ``Generator.uniform(low,
    high)`` is then ``low + (high - low) * u``.
    """
    with np.errstate(over="ignore"):
        s0, s1, i0, i1 = (states[:, k].copy() for k in range(4))
        inc_hi = (i0 << np.uint64(1)) | (i1 >> _S63)
        inc_lo = (i1 << np.uint64(1)) | np.uint64(1)
        hi, lo = inc_hi, inc_lo  # state = 0; step: state = inc
        lo2 = lo + s1  # state += initstate
        hi = hi + s0 + (lo2 < lo).astype(np.uint64)
        hi, lo = _pcg_step(hi, lo2, inc_hi, inc_lo)
        out = np.empty((len(states), n_draws))
        for d in range(n_draws):
            hi, lo = _pcg_step(hi, lo, inc_hi, inc_lo)
            x = hi ^ lo
            rot = hi >> _S58
            word = (x >> rot) | (x << ((np.uint64(64) - rot) & np.uint64(63)))
            out[:, d] = (word >> _S11).astype(np.float64) * (1.0 / 9007199254740992.0)
    return out


def check_against_numpy(root: int, trials) -> bool:
    """Do keys and first draws of a sample of these trials match numpy's own objects?"""
    trials = np.asarray(trials)
    if len(trials) == 0:
        return True
    if int(trials.max()) >= 2**32:
        return False
    sample = np.unique(np.concatenate([trials[:2], trials[-2:]]))
    keys = trial_keys(root, sample)
    gens = TrialGenerators(root, sample)
    for j, t in enumerate(sample):
        seq = np.random.SeedSequence(root, spawn_key=(int(t),))
        if keys[j] != seq.generate_state(1, np.uint64)[0]:
            return False
        want = np.random.default_rng(seq).random(3).tolist()
        if gens[j].random(3).tolist() != want:
            return False
        if uniform_doubles(gens.states[j : j + 1], 3)[0].tolist() != want:
            return False
    return True
