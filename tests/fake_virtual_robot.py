"""Stand-in for ``losavoid virtual-robot`` in rig tests of the PC side: a FakeRobot on a pty.

Same arguments and first output line (``link: /dev/pts/N``); exits on SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from losavoid.robot.protocol import load_key
from losavoid.scenario import load_scenario
from robot_fakes import FakeRobot


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario")
    ap.add_argument("--mocap")
    ap.add_argument("--key-file")
    a = ap.parse_args()
    sc = load_scenario(a.scenario)
    port = int(a.mocap.rsplit(":", 1)[1])
    o = sc.obstacles[0]
    s = sc.robot.start
    robot = FakeRobot(
        port,
        start=(s.x, s.y, s.heading),
        obstacle=(o.start.x, o.start.y),
        obstacle_velocity=(o.velocity.x, o.velocity.y),
        key=load_key(a.key_file),
    )
    print(f"link: {robot.device}", flush=True)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    done.wait()
    robot.close()


if __name__ == "__main__":
    main()
