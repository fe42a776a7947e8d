"""A small run of bench/bench_frames.py's fuzz (the bench runs 1,000,000 inputs): mutated,
forged, reflected, reordered, wrapped, foreign-robot and pre-reboot frames, none accepted,
and the firmware codec agreeing with the host receiver on every input it gets."""

import importlib.util
from pathlib import Path

BENCH = Path(__file__).parents[1] / "bench" / "bench_frames.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_frames", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fuzz_accepts_no_bad_frame_on_either_end():
    bench = _bench()
    bench.N_SIGNED = 3000
    bench.N_DIFF_EVERY = 2
    crashes, bad, by_kind, disagree, diff_n = bench.fuzz_signed()
    assert (crashes, bad, disagree) == (0, 0, 0)
    assert diff_n == 1500
    for kind in (*bench.STALE, "forged", "replay", "bitflip"):
        assert by_kind.get(kind, 0) > 100, kind
