"""`make interop`: a thesis run's live view read by Foxglove's own JavaScript client.

Plays thesis-2 (the robot's run simulated, then played at ``--rate`` times real time) on a live
view, and runs ``interop/foxglove_client.mjs`` (``@foxglove/ws-protocol`` under Node, from the
scratch folder the Makefile installed it in) against it, offering only the
``foxglove.websocket.v1`` subprotocol. Prints the client's report per channel; exit 1 unless
every channel had a real schema and decoded.

Usage: python interop/run_interop.py SCRATCH_DIR [--scenario thesis-2] [--rate 8]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("scratch", type=Path)
    ap.add_argument("--scenario", default="thesis-2")
    ap.add_argument("--rate", type=float, default=8.0)
    args = ap.parse_args()
    from losavoid.foxglove.live_run import play_run
    from losavoid.foxglove.scene import TOPICS, SceneLog
    from losavoid.runs import run_scenario
    from losavoid.scenario import load_scenario

    script = args.scratch / "foxglove_client.mjs"
    shutil.copy(Path(__file__).with_name("foxglove_client.mjs"), script)
    run = run_scenario(load_scenario(args.scenario))
    seconds = run.scenario.duration / args.rate + 4.0
    log = SceneLog(run.scenario, live_port=0)
    try:
        client = subprocess.Popen(
            ["node", script.name, f"ws://127.0.0.1:{log.port}", f"{seconds:.1f}"],
            cwd=args.scratch,
            stdout=subprocess.PIPE,
            text=True,
        )
        time.sleep(1.5)  # connected and subscribed before the data flows
        player = threading.Thread(
            target=play_run, args=(run, log), kwargs={"speed": args.rate, "log_rate": 20.0}
        )
        player.start()
        out, _ = client.communicate(timeout=seconds + 30)
        player.join()
    finally:
        log.close()
    report = json.loads(out.strip().splitlines()[-1])
    print(f"@foxglove/ws-protocol client, subprotocol {report['subprotocol']}, {report['server']}")
    for topic, ch in sorted(report["channels"].items()):
        problems = "; ".join(ch["problems"]) or "ok"
        row = f"{topic:20s} {ch['encoding']:8s} {ch['schema']:26s} {ch['decoded']:6d}"
        print(f"  {row}  {problems}")
    missing = set(TOPICS) - set(report["channels"])
    if missing:
        print(f"channels not advertised: {sorted(missing)}")
    ok = report["ok"] and not missing and client.returncode == 0
    print("interop: " + ("every channel decoded" if ok else "FAILED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
