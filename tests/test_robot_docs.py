"""docs/robot.md's firmware tables say what the firmware's config.py holds."""

import re
from pathlib import Path

from losavoid.robot import protocol as proto
from losavoid_fw import config

DOC = Path(__file__).parents[1] / "docs" / "robot.md"


def _section(text: str, title: str) -> str:
    start = text.index(title)
    nxt = re.search(r"^#{2,3} ", text[start + len(title) :], re.M)
    return text[start : start + len(title) + (nxt.start() if nxt else len(text))]


def test_settings_table_matches_config():
    table = _section(DOC.read_text(), "### Settings")
    rows = dict(re.findall(r"^\| `([\w.]+)` \| (-?[\d.]+) \|", table, re.M))
    expected = {
        **config.LIMITS,
        **config.WATCHDOG,
        **config.LOOP,
        **config.ROBOT,
        **config.PID,
        **config.SAFETY,
        **config.KILL,
        **config.LINK,
        "address": config.DRIVER["address"],
        "baud": config.DRIVER["baud"],
    }
    assert set(rows) == set(expected)
    for name, value in expected.items():
        assert float(rows[name]) == float(value), name


def test_wire_tables_match_protocol():
    text = _section(DOC.read_text(), "## Wire format")
    rows = re.findall(r"^\| `(\w+)` \| (\d) \| (\d+) \|", text, re.M)
    assert {n: (int(t), int(b)) for n, t, b in rows} == {
        k.name: (int(k), proto.PAYLOADS[k].size) for k in proto.MsgType
    }
    signed_cmd = len(proto.pack(proto.CmdVel(1, 2, 3), 0, 0, b"k" * 16))
    assert f"A signed `CMD_VEL` is {signed_cmd} bytes before COBS" in text
    telem_wire = len(proto.encode(proto.Telem(0, 0, 0, 0, 0, 0, 0, 0, 0), 0, 0, b"k" * 16))
    assert f"a signed `TELEM` {telem_wire} on the wire" in text
