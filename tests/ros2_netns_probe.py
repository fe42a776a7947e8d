"""Run inside a private network namespace (tests/test_ros2_default_discovery.py starts it).

``python ros2_netns_probe.py host DIR``: in namespace A (the "robot PC": lo, and veth ``va``
10.231.0.1 with a multicast route), starts a "remote host" namespace B (``unshare --net``,
veth ``vb`` 10.231.0.2) and then, with no DDS configuration anywhere (no CYCLONEDDS_URI,
no ROS_* variables, Cyclone's defaults, as a stock ROS 2 node has them):

1. ``losavoid sim-ros2`` with defaults; an independent participant in A (its own IDL types,
   nothing of losavoid's) discovers its topics and drives it, first with a Twist, then with
   a TwistStamped; the remote participant in B sees the topics too (what the subnet default
   exposes);
2. ``losavoid sim-ros2 --localhost``: a participant in A configured as a ROS 2 node with
   ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` is (the same machine) finds and drives it; the
   one in B, even told A's address as a static peer, sees nothing of it.

``python ros2_netns_probe.py remote DIR`` is B's side: it writes the topics it discovers to
DIR/remote-N.json (N = phase) until DIR/done exists. Results go to DIR/result.json.
"""

# no `from __future__ import annotations`: cyclonedds resolves the field annotations itself

import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t
from cyclonedds.idl.annotations import final
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

CLEAN = ("CYCLONEDDS_URI", "LOSAVOID_ROS2_LOCALHOST", "ROS_DOMAIN_ID", "ROS_LOCALHOST_ONLY")
CLEAN += ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")


# --- ROS 2 types written here from the message definitions, not taken from losavoid ---------
@dataclass
@final
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
@final
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
@final
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
@final
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
@final
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
@final
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
@final
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0


@dataclass
@final
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
@final
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


# what rmw_cyclonedds_cpp gives Cyclone for ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
LOCALHOST_XML = (
    "<CycloneDDS><Domain><General><AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
    '<Peers><Peer address="localhost"/></Peers></Discovery></Domain></CycloneDDS>'
)


def _qos(reliable: bool) -> Qos:
    rel = Policy.Reliability.Reliable(0) if reliable else Policy.Reliability.BestEffort
    return Qos(
        rel,
        Policy.History.KeepLast(10),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True)


def topics_seen(participant, seconds: float, want: set[str] | None = None) -> dict:
    """DDS topic name -> type names of the writers and readers discovered in ``seconds``."""
    from cyclonedds.builtin import BuiltinTopicDcpsSubscription

    pubs = BuiltinDataReader(participant, BuiltinTopicDcpsPublication)
    subs = BuiltinDataReader(participant, BuiltinTopicDcpsSubscription)
    seen: dict[str, set] = {}
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for kind, reader in (("pub", pubs), ("sub", subs)):
            for e in reader.take(64):
                if (e.topic_name or "").startswith("rt/"):
                    seen.setdefault(f"{kind} {e.topic_name}", set()).add(e.type_name)
        if want is not None and want <= set(seen) and end - time.monotonic() > 1.0:
            end = time.monotonic() + 1.0  # all wanted seen: a second more for the rest
        time.sleep(0.1)
    return {k: sorted(v) for k, v in seen.items()}


def remote(out: Path) -> None:
    """Namespace B: wait for vb, configure it, then report what a default participant sees."""
    while not (out / "vb-moved").exists():
        time.sleep(0.05)
    sh("ip", "link", "set", "lo", "up")
    sh("ip", "addr", "add", "10.231.0.2/24", "dev", "vb")
    sh("ip", "link", "set", "vb", "up")
    sh("ip", "route", "add", "224.0.0.0/4", "dev", "vb")
    (out / "remote-ready").write_text("")
    phase = 0
    while not (out / "done").exists():
        if not (out / f"remote-go-{phase}").exists():
            time.sleep(0.05)
            continue
        # a process per phase, as Cyclone keeps some settings per process
        subprocess.run([sys.executable, __file__, "remote-phase", str(out), str(phase)])
        phase += 1


def remote_phase(out: Path, phase: int) -> None:
    """Phase N on domain N; phase 1 with the robot PC's address as a static peer."""
    cfg = (out / f"remote-go-{phase}").read_text()
    domain = Domain(phase, cfg) if cfg else None
    p = DomainParticipant(phase)
    seen = topics_seen(p, 8.0, {"pub rt/robot/pose"})
    (out / f"remote-{phase}.json").write_text(json.dumps(seen))
    del domain


def _drive(participant, stamped: bool, speed: float, seconds: float):
    """Publish a (stamped) twist at 50 Hz; the robot's poses meanwhile."""
    kind = TwistStamped if stamped else Twist
    topic = Topic(participant, "rt/cmd_vel", kind)
    w = DataWriter(participant, topic, _qos(True))
    poses = DataReader(participant, Topic(participant, "rt/robot/pose", PoseStamped), _qos(False))
    end = time.monotonic() + 3.0
    while not w.get_matched_subscriptions() and time.monotonic() < end:
        time.sleep(0.05)
    got = []
    end = time.monotonic() + seconds
    tw = Twist(linear=Vector3(x=speed), angular=Vector3())
    while time.monotonic() < end:
        w.write(TwistStamped(header=Header(frame_id="base_link"), twist=tw) if stamped else tw)
        got += [s for s in poses.take(64) if getattr(s.sample_info, "valid_data", True)]
        time.sleep(0.02)
    return got, w, poses


def host(out: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in CLEAN}
    os.environ.clear()
    os.environ.update(env)
    sh("ip", "link", "set", "lo", "up")
    sh("ip", "link", "add", "va", "type", "veth", "peer", "name", "vb")
    sh("ip", "addr", "add", "10.231.0.1/24", "dev", "va")
    sh("ip", "link", "set", "va", "up")
    sh("ip", "route", "add", "224.0.0.0/4", "dev", "va")
    b = subprocess.Popen(["unshare", "--net", sys.executable, __file__, "remote", str(out)])
    result: dict = {}
    sims = []
    try:
        time.sleep(0.3)
        sh("ip", "link", "set", "vb", "netns", str(b.pid))
        (out / "vb-moved").write_text("")
        while not (out / "remote-ready").exists():
            time.sleep(0.05)
        scenario = out / "short.yaml"
        cli = [sys.executable, "-m", "losavoid.cli.app", "sim-ros2", str(scenario)]
        for phase, extra in enumerate(([], ["--localhost"])):
            sim = subprocess.Popen(
                [
                    *cli,
                    "--out",
                    str(out / f"sim-{phase}"),
                    "--wait-timeout",
                    "30",
                    *extra,
                    "--domain-id",
                    str(phase),
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
            sims.append(sim)
            first = sim.stdout.readline()  # "sim-ros2 ...: domain N, waiting for ..."
            assert "waiting for" in first, first
            peer = (
                "<CycloneDDS><Domain><Discovery><Peers><Peer address='10.231.0.1'/></Peers>"
                "</Discovery></Domain></CycloneDDS>"
                if phase
                else ""
            )
            # the stock node: a process of its own (Cyclone keeps some settings per process).
            # The remote host looks only once it exists (a remote SPDP sent before it would be
            # resent only 30 s later), and it stays until the remote host has looked.
            node = subprocess.Popen([sys.executable, __file__, "local", str(out), str(phase)])
            deadline = time.monotonic() + 60.0
            while not (out / f"local-up-{phase}").exists():
                if time.monotonic() > deadline or node.poll() is not None:
                    raise RuntimeError(f"the local node of phase {phase} did not come up")
                time.sleep(0.05)
            (out / f"remote-go-{phase}").write_text(peer)
            if node.wait(timeout=120) != 0:
                raise RuntimeError(f"the local node of phase {phase} failed")
            local = json.loads((out / f"local-{phase}.json").read_text())
            sim_out, _ = sim.communicate(timeout=120)
            summary = json.loads((out / f"sim-{phase}" / "summary.json").read_text())
            while not (out / f"remote-{phase}.json").exists():
                time.sleep(0.1)
            result[f"phase{phase}"] = local | {
                "summary": {k: summary[k] for k in ("commands_received", "commands_stamped")},
                "sim_rc": sim.returncode,
                "sim_out": sim_out[-2000:],
                "remote": json.loads((out / f"remote-{phase}.json").read_text()),
            }
    finally:
        (out / "done").write_text("")
        for sim in sims:
            sim.kill()
        b.wait(timeout=30)
    (out / "result.json").write_text(json.dumps(result, indent=1))


def local(out: Path, phase: int) -> None:
    """A stock node on the robot PC: discover, then drive with a Twist and a TwistStamped.

    Phase 0: no configuration, Cyclone's defaults, as a ROS 2 node on the default range
    (SUBNET) has them; phase 1: a ROS 2 node with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
    """
    domain = Domain(phase, LOCALHOST_XML) if phase else None
    p = DomainParticipant(phase)
    (out / f"local-up-{phase}").write_text("")  # the remote host may look now
    want = {"pub rt/robot/pose", "pub rt/odom", "pub rt/tf", "sub rt/cmd_vel"}
    seen = topics_seen(p, 15.0, want)
    twist_poses, *_keep1 = _drive(p, False, 0.4, 1.5)
    stamped_poses, *_keep2 = _drive(p, True, 0.4, 1.5)
    moved = [0.0, 0.0]
    if twist_poses and stamped_poses:
        a, b, c = (twist_poses[0], twist_poses[-1], stamped_poses[-1])
        a, b, c = a.pose.position, b.pose.position, c.pose.position
        moved = [math.hypot(b.x - a.x, b.y - a.y), math.hypot(c.x - b.x, c.y - b.y)]
    report = {"seen": seen, "moved_twist": moved[0], "moved_stamped": moved[1]}
    (out / f"local-{phase}.json").write_text(json.dumps(report))
    end = time.monotonic() + 60.0  # alive (and discoverable) until the remote host has looked
    while not (out / f"remote-{phase}.json").exists() and time.monotonic() < end:
        time.sleep(0.1)
    del domain


if __name__ == "__main__":
    if sys.argv[1] in ("local", "remote-phase"):
        {"local": local, "remote-phase": remote_phase}[sys.argv[1]](
            Path(sys.argv[2]), int(sys.argv[3])
        )
    else:
        {"host": host, "remote": remote}[sys.argv[1]](Path(sys.argv[2]))
