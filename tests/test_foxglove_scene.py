"""SceneLog: every channel lands in the MCAP with schema and count; the file appears atomically."""

from __future__ import annotations

import json
import math
import re
import socket
from pathlib import Path

import pytest
from mcap.reader import make_reader

from losavoid.foxglove.layout import layout_json
from losavoid.foxglove.scene import (
    STATE_SCHEMA,
    TOPIC_PATH,
    TOPIC_STATE,
    TOPICS,
    SceneLog,
    SceneLogError,
)
from losavoid.scenario import load_scenario


def read_mcap(path):
    """{topic: (schema name, encoding, [decoded JSON or raw bytes])}."""
    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            name = schema.name if schema else None
            entry = out.setdefault(channel.topic, (name, channel.message_encoding, []))
            data = message.data
            entry[2].append(json.loads(data) if channel.message_encoding == "json" else data)
    return out


def test_every_channel_with_schema_and_count(tmp_path):
    sc = load_scenario("thesis-2")
    target = tmp_path / "sub" / "log.mcap"
    n = 250  # 2.5 s at 10 ms: the path goes out at t = 0, 1, 2
    with SceneLog(sc, target, time_origin_ns=0, static_period=1.0) as log:
        for k in range(n):
            t = k * 0.01
            log.log_step(t, (t, t, 0.785), [(5.0, 5.0)], 6.0 - t, 0.1 * k, k > 100, 0.5, -0.2)
            assert not target.exists(), "the final name appears only on close"
        log.log_json("/robot/link", 0.5, {"rtt_ms": 3.0})
    assert target.exists() and not list(target.parent.glob(".*.part"))
    got = read_mcap(target)
    assert set(got) == {*TOPICS, "/robot/link"}
    for topic in TOPICS:
        expect = 3 if topic == TOPIC_PATH else n
        assert len(got[topic][2]) == expect == log.counts[topic], topic
    assert got["/scene/robot"][0] == "foxglove.SceneUpdate"
    assert got["/tf"][0] == "foxglove.FrameTransforms"
    assert got["/robot/pose"][0] == "foxglove.PoseInFrame"
    name, encoding, states = got[TOPIC_STATE]
    assert (name, encoding) == ("losavoid.State", "json")
    assert [s["active"] for s in states] == [k > 100 for k in range(n)]
    assert states[10]["d"] == pytest.approx(6.0 - 0.1)
    assert states[-1]["lambda"] == pytest.approx(math.atan2(5 - 2.49, 5 - 2.49))
    assert got["/robot/link"][2] == [{"rtt_ms": 3.0}]


def test_flush_puts_the_messages_in_the_temporary_file(tmp_path):
    sc = load_scenario("thesis-2")
    with SceneLog(sc, tmp_path / "f.mcap") as log:
        (part,) = tmp_path.glob(".f.mcap.*.part")
        before = part.stat().st_size
        for k in range(50):
            log.log_step(k * 0.01, (0, 0, 0), [(5, 5)], 6.0, 0.0, False, 0.5, 0.0)
        log.flush()
        assert part.stat().st_size > before + 50 * 100  # 50 steps of 8 channels are in it
    assert (tmp_path / "f.mcap").exists()


def test_log_times_follow_scenario_time(tmp_path):
    sc = load_scenario("thesis-2")
    with SceneLog(sc, tmp_path / "a.mcap", time_origin_ns=10**18) as log:
        for t in (0.0, 0.5, 1.25):
            log.log_step(t, (0, 0, 0), [(5, 5)], float("nan"), 0.0, False, 0.5, 0.0)
    with open(tmp_path / "a.mcap", "rb") as f:
        times = [m.log_time for _, c, m in make_reader(f).iter_messages() if c.topic == TOPIC_STATE]
    assert times == [10**18, 10**18 + 500_000_000, 10**18 + 1_250_000_000]
    assert read_mcap(tmp_path / "a.mcap")[TOPIC_STATE][2][0]["d"] is None  # NaN -> null


def test_extra_json_topics_with_their_schema(tmp_path):
    sc = load_scenario("thesis-2")
    schema = {"title": "my.Record", "type": "object", "properties": {"v": {"type": "number"}}}
    with SceneLog(
        sc, tmp_path / "j.mcap", json_topics={"/my/record": schema, "/free": None}
    ) as log:
        log.log_json("/my/record", 0.1, {"v": 2.0})
        log.log_json("/free", 0.2, {"anything": [1, 2]})
    got = read_mcap(tmp_path / "j.mcap")
    assert got["/my/record"][:2] == ("my.Record", "json") and got["/my/record"][2] == [{"v": 2.0}]
    assert got["/free"][2] == [{"anything": [1, 2]}]


def test_bad_sinks_fail_at_start(tmp_path):
    sc = load_scenario("thesis-2")
    with pytest.raises(SceneLogError):
        SceneLog(sc)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(SceneLogError, match="live_port"):
            SceneLog(sc, tmp_path / "x.mcap", live_port=port)
    assert not list(tmp_path.iterdir()), "a failed start leaves no file behind"
    with SceneLog(sc, tmp_path / "y.mcap") as log, pytest.raises(ValueError, match="topic"):
        log.log_json("no-slash", 0.0, {})


def test_shipped_layout_is_current_and_names_real_topics_and_fields():
    shipped = Path(__file__).parents[1] / "docs" / "foxglove-layout.json"
    assert shipped.read_text() == layout_json(), "regenerate: python -m losavoid.foxglove.layout"
    layout = json.loads(shipped.read_text())
    text = json.dumps(layout)
    topics = set(re.findall(r'"(/[a-z_/]+)[".]', text))
    assert topics and topics <= set(TOPICS)
    fields = set(re.findall(r'"/losavoid/state\.([a-z_]+)"', text))
    assert fields >= {"d", "eta", "cmd_speed", "cmd_turn_rate", "active"}
    assert fields <= set(STATE_SCHEMA["properties"])
