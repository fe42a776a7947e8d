"""`run --live` and `run --mcap`: a Foxglove WebSocket client sees every channel; MCAP counts."""

from __future__ import annotations

import json
import struct
import threading
import time

import pytest
from mcap.reader import make_reader
from typer.testing import CliRunner
from websockets.sync.client import connect

from losavoid.cli.app import app
from losavoid.foxglove.live_run import play_run, step_indices
from losavoid.foxglove.scene import TOPIC_PATH, TOPICS, SceneLog
from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario

# foxglove-sdk >= 0.30 speaks foxglove.sdk.v1, the successor of foxglove.websocket.v1 with the
# same JSON ops and binary message frame; a client offers both, as the Foxglove app does.
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
OP_MESSAGE_DATA = 0x01
runner = CliRunner()


@pytest.fixture(scope="module")
def short_run():
    """Thesis case 2 cut to 6 s (the robot is on its way to the obstacle)."""
    sc = load_scenario("thesis-2").model_copy(update={"duration": 6.0})
    return run_scenario(sc)


@pytest.mark.parametrize(
    "offer",
    [SUBPROTOCOLS, ["foxglove.websocket.v1"], ["foxglove.sdk.v1"]],
    ids=["both", "websocket.v1-only", "sdk.v1-only"],
)
def test_live_client_gets_every_channel(short_run, offer):
    log = SceneLog(short_run.scenario, live_port=0)
    url = f"ws://127.0.0.1:{log.port}"
    seen: dict[str, int] = {}
    with connect(url, subprotocols=offer, open_timeout=10, close_timeout=1, proxy=None) as ws:
        assert ws.subprotocol == offer[0]
        channels = {}
        deadline = time.monotonic() + 10
        while set(channels.values()) != set(TOPICS) and time.monotonic() < deadline:
            frame = json.loads(ws.recv(timeout=5))
            if frame["op"] == "advertise":
                channels.update({c["id"]: c["topic"] for c in frame["channels"]})
                schemas = {c["topic"]: c["schemaName"] for c in frame["channels"]}
        assert set(channels.values()) == set(TOPICS)
        assert schemas["/scene/los"] == "foxglove.SceneUpdate"
        assert schemas["/losavoid/state"] == "losavoid.State"
        subs = [{"id": k, "channelId": cid} for k, cid in enumerate(channels)]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        by_sub = {s["id"]: channels[s["channelId"]] for s in subs}
        time.sleep(0.3)  # let the server register the subscriptions before the data flows
        player = threading.Thread(
            target=play_run, args=(short_run, log), kwargs={"speed": 6.0, "log_rate": 20.0}
        )
        player.start()
        try:
            deadline = time.monotonic() + 15
            while set(seen) != set(TOPICS) and time.monotonic() < deadline:
                frame = ws.recv(timeout=5)
                if isinstance(frame, bytes) and frame[0] == OP_MESSAGE_DATA:
                    sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                    topic = by_sub[sub_id]
                    seen[topic] = seen.get(topic, 0) + 1
                    if topic == "/losavoid/state":
                        state = json.loads(frame[13:])
                        assert 0.0 <= state["t"] <= 6.0 and state["cmd_speed"] >= 0.0
        finally:
            player.join()
    log.close()  # after the client has closed: a server gone first makes it wait out its timeout
    assert set(seen) == set(TOPICS), f"no message on {set(TOPICS) - set(seen)}"


def test_a_client_offering_no_foxglove_subprotocol_is_refused(short_run):
    from websockets.exceptions import ConnectionClosedError

    log = SceneLog(short_run.scenario, live_port=0)
    try:
        with connect(
            f"ws://127.0.0.1:{log.port}", subprotocols=["chat"], open_timeout=5, proxy=None
        ) as ws:
            with pytest.raises(ConnectionClosedError) as err:
                ws.recv(timeout=5)
            assert err.value.rcvd.code == 1002
    finally:
        log.close()


def test_cli_mcap_has_every_channel_with_its_count(tmp_path):
    scenario = tmp_path / "short.yaml"
    base = load_scenario("thesis-2").model_dump(mode="json")
    base.update(duration=3.0)
    scenario.write_text(json.dumps(base))  # JSON is YAML
    target = tmp_path / "run.mcap"
    res = runner.invoke(
        app, ["run", str(scenario), "--out", str(tmp_path / "o"), "--mcap", str(target)]
    )
    assert res.exit_code == 0, res.output
    n_steps = round(3.0 / 0.01) + 1
    n_logged = len(step_indices(n_steps, 0.01, 20.0))
    assert n_logged == 61  # every 5th of 301 rows
    counts = {}
    with open(target, "rb") as f:
        summary = make_reader(f).get_summary()
        for cid, ch in summary.channels.items():
            counts[ch.topic] = summary.statistics.channel_message_counts[cid]
    assert set(counts) == set(TOPICS)
    for topic in TOPICS:
        expect = 4 if topic == TOPIC_PATH else n_logged  # the path at t = 0, 1, 2, 3 s
        assert counts[topic] == expect, topic


def test_cli_rejects_bad_rate():
    res = runner.invoke(app, ["run", "thesis-2", "--live", "--rate", "0"])
    assert res.exit_code == 2
    assert "rate" in res.output and "0.0" in res.output


def test_robot_log_served_live_without_a_file():
    """`robot --live` without --log: the runtime's log channels are served, no file written."""
    from losavoid.robot.log import TOPICS as LOG_TOPICS
    from losavoid.robot.log import LogWriter

    writer = LogWriter(None, load_scenario("thesis-2"), live_port=0)
    url = f"ws://127.0.0.1:{writer.scene.port}"
    with connect(
        url, subprotocols=SUBPROTOCOLS, open_timeout=10, close_timeout=1, proxy=None
    ) as ws:
        channels = {}
        while not set(LOG_TOPICS) <= set(channels.values()):
            frame = json.loads(ws.recv(timeout=5))
            if frame["op"] == "advertise":
                channels.update({c["id"]: c["topic"] for c in frame["channels"]})
        wanted = {cid for cid, topic in channels.items() if topic == "/losavoid/event"}
        subs = [{"id": 1, "channelId": cid} for cid in wanted]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        time.sleep(0.3)
        writer.event(0.5, "arm", "live test")
        frame = ws.recv(timeout=5)
        while not isinstance(frame, bytes):
            frame = ws.recv(timeout=5)
        assert json.loads(frame[13:]) == {"t": 0.5, "kind": "arm", "detail": "live test"}
    writer.close()
    assert writer.path is None and set(TOPICS) <= set(channels.values())
