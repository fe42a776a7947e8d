"""A Dask worker process killed in the middle of a sweep: every trial still comes back once."""

from __future__ import annotations

import logging
import os
import signal

import pandas as pd

from losavoid.experiments.sweep import run_sweep
from test_sweep_common import read_sorted, write_spec


def test_sweep_survives_a_killed_dask_worker(tmp_path):
    from distributed import Client, LocalCluster

    spec = write_spec(tmp_path, trials=40, chunk_size=8, fixed={**_fixed(), "duration": 6.0})
    straight = tmp_path / "straight.parquet"
    run_sweep(spec, straight, processes=1)

    out = tmp_path / "dask.parquet"
    killed: list[tuple[int, int]] = []
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = sorted(client.run(os.getpid).values())

        def kill_a_worker(chunk, done, total):
            if not killed:
                os.kill(pids[0], signal.SIGKILL)  # the nanny restarts it; its tasks are rerun
                killed.append((done, total))

        # as `losavoid sweep --scheduler ADDRESS` does: a client of its own to the cluster
        address = cluster.scheduler_address
        res = run_sweep(spec, out, scheduler=address, on_chunk=kill_a_worker, retries=3)
        assert res.computed_chunks == res.n_chunks == 20

    assert killed and killed[0][0] < killed[0][1]  # killed with most of the sweep still to run
    got = read_sorted(out)
    assert got["trial"].is_unique and list(got["trial"]) == list(range(160))
    pd.testing.assert_frame_equal(got, read_sorted(straight), check_exact=True)


def _fixed():
    from test_sweep_common import TINY

    return dict(TINY["fixed"])


def test_an_unreachable_scheduler_is_one_line_naming_it(tmp_path):
    """``sweep --scheduler`` at an address nobody answers: one line, exit 2, no traceback."""
    import dask
    from typer.testing import CliRunner

    from losavoid.cli.app import app

    spec = write_spec(tmp_path)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        res = CliRunner().invoke(
            app, ["sweep", str(spec), "--out", str(tmp_path / "o.parquet"),
                  "--scheduler", "tcp://127.0.0.1:9", "--no-progress"],
        )  # fmt: skip
    assert res.exit_code == 2, res.output
    assert "--scheduler tcp://127.0.0.1:9" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "o.parquet").exists()
