"""Faults marked where a reader looks: the run figure's title and axes, the MCAP's 3D view,
and no channel of a robot log without a schema."""

from __future__ import annotations

import json

from mcap.reader import make_reader

from losavoid.robot.log import LogWriter, read_log
from losavoid.robot.replay import log_faults, log_summary
from losavoid.scenario import load_scenario
from losavoid.viz.plots import plot_run
from test_robot_replay import _log_from_sim


def _faulted_log():
    log, _sim, sc = _log_from_sim("thesis-1")
    log.events += [
        {"t": 0.0, "kind": "armed", "detail": ""},
        {"t": 7.5, "kind": "estop", "detail": "robot pose 0.250 s old (max 0.2)"},
    ]
    log.telem.append({"t": 7.52, "state": "FAULT", "fault": "TRACKING"})
    return log, sc


def test_a_faulted_run_says_so_in_its_figure():
    log, sc = _faulted_log()
    summary = log_summary(log, sc)
    assert [f["kind"] for f in summary["faults"]] == ["estop", "firmware"]
    assert summary["faults"][1] == {"t": 7.52, "kind": "firmware", "detail": "FAULT TRACKING"}
    from losavoid.robot.replay import log_trajectory

    fig = plot_run(log_trajectory(log, sc), sc, summary)
    title = fig._suptitle.get_text()
    assert "STOPPED: estop at t = 7.5 s (robot pose 0.250 s old" in title
    assert "safety distance kept" not in title
    marks = [ln for ax in fig.axes for ln in ax.lines if ln.get_color() == "red"]
    assert len(marks) == 2 * 2 and marks[0].get_xdata()[0] == 7.5  # both faults, d and eta axes
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_a_clean_run_has_no_fault_marks():
    log, _sim, _sc = _log_from_sim("thesis-1")
    assert log_faults(log) == []


def test_the_mcap_marks_an_estop_where_the_robot_was_and_every_channel_has_a_schema(tmp_path):
    sc = load_scenario("thesis-2")
    w = LogWriter(tmp_path / "run.mcap", sc)
    m = {
        "x": 1.0,
        "y": 2.0,
        "heading": 0.5,
        "range": 3.0,
        "d": 3.2,
        "lambda": 0.1,
        "eta": 0.0,
        "bearing": 0.0,
        "ox": 4.0,
        "oy": 5.0,
        "ts": 1.0,
        "active": False,
    }
    w.measurement(1.0, m)
    w.write("/losavoid/loop", 1.0, {"period": 0.02, "overrun": True})
    w.event(1.1, "estop", "firmware reports FAULT (fault TRACKING)")
    w.close()
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = summary.schemas
        for ch in summary.channels.values():
            schema = schemas.get(ch.schema_id)
            assert schema is not None and schema.data, f"{ch.topic}: no schema"
            if ch.message_encoding == "json":
                assert json.loads(schema.data)["properties"], ch.topic
        faults = [(ch.topic, msg) for _s, ch, msg in reader.iter_messages(topics=["/scene/fault"])]
    assert len(faults) == 1
    assert b"ESTOP: firmware reports FAULT (fault TRACKING)" in faults[0][1].data
    assert read_log(tmp_path / "run.mcap").events[-1]["kind"] == "estop"


def test_a_json_channel_made_on_first_use_gets_a_schema_from_its_fields(tmp_path):
    from losavoid.foxglove.scene import json_schema_of

    s = json_schema_of("/x/y", {"a": 1, "b": 2.5, "c": True, "d": "s", "e": [1], "f": {}})
    assert s["title"] == "losavoid.x.y"
    assert [v["type"] for v in s["properties"].values()] == [
        "integer",
        "number",
        "boolean",
        "string",
        "array",
        "object",
    ]
