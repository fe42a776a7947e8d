"""Wire compatibility with ROS 2: our IDL structs against the reference CDR of `rosbags`.

For every message type, random messages (fields taken from the ROS 2 message
definitions that ``rosbags`` ships) are serialised both ways and must agree byte
for byte, and each side decodes the other's bytes.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Nodetype

from losavoid.robot import ros2_msgs as m

STORES = {s: get_typestore(s) for s in (Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY)}
REF = STORES[Stores.ROS2_HUMBLE]
OURS = {m.ros_type_name(c): c for c in m.MESSAGE_TYPES}

BASE = {
    "float64": st.floats(allow_nan=False, width=64),
    "int32": st.integers(-(2**31), 2**31 - 1),
    "uint32": st.integers(0, 2**32 - 1),
    "bool": st.booleans(),
    "string": st.text(st.characters(blacklist_characters="\x00", codec="utf-8"), max_size=24),
}


def tree(name: str) -> st.SearchStrategy:
    """Random field values of message ``name``: a dict per message, in definition order."""
    parts = {}
    for field, (node, spec) in REF.get_msgdef(name).fields:
        if node == Nodetype.BASE:
            parts[field] = BASE[spec[0]]
        elif node == Nodetype.NAME:
            parts[field] = tree(spec)
        elif node == Nodetype.ARRAY:
            (inner, (kind, _)), n = spec
            assert inner == Nodetype.BASE
            parts[field] = st.lists(BASE[kind], min_size=n, max_size=n)
        elif node == Nodetype.SEQUENCE:  # of messages (tf2_msgs/TFMessage's transforms)
            (inner, inner_spec), _ = spec
            assert inner == Nodetype.NAME
            parts[field] = st.lists(tree(inner_spec), max_size=3)
        else:  # pragma: no cover - nothing else in the messages we carry
            raise AssertionError(f"{name}.{field}: node {node}")
    return st.fixed_dictionaries(parts)


def _build(name: str, values: dict, make) -> object:
    fields = dict(REF.get_msgdef(name).fields)
    out = {}
    for k, v in values.items():
        node, spec = fields[k]
        if node == Nodetype.NAME:
            out[k] = _build(spec, v, make)
        elif node == Nodetype.SEQUENCE:
            out[k] = [_build(spec[0][1], item, make) for item in v]
        else:
            out[k] = v
    return make(name, out)


def ours(name, values):
    return _build(name, values, lambda n, kw: OURS[n](**kw))


def reference(name, values):
    import numpy as np

    def make(n, kw):
        kw = {
            k: np.asarray(v, dtype=np.float64)
            if isinstance(v, list) and all(isinstance(x, float) for x in v)
            else v
            for k, v in kw.items()
        }
        return REF.types[n](**kw)

    return _build(name, values, make)


def test_every_type_is_a_ros2_message_with_its_dds_name_and_fields():
    for cls in m.MESSAGE_TYPES:
        name = m.ros_type_name(cls)
        pkg, _, short = name.split("/")
        assert m.dds_type_name(cls) == f"{pkg}::msg::dds_::{short}_"
        for store in STORES.values():
            ref_fields = [f for f, _ in store.get_msgdef(name).fields]
            assert list(cls.__dataclass_fields__) == ref_fields, name


@pytest.mark.parametrize("name", sorted(OURS))
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_cdr_bytes_match_rosbags_both_ways(name, data):
    values = data.draw(tree(name))
    mine = ours(name, values)
    ref = reference(name, values)
    ref_bytes = bytes(REF.serialize_cdr(ref, name))
    my_bytes = mine.serialize()
    assert my_bytes == ref_bytes
    assert my_bytes[:4] == b"\x00\x01\x00\x00"  # XCDR1, little endian: what ROS 2 sends
    assert OURS[name].deserialize(ref_bytes) == mine
    back = REF.deserialize_cdr(my_bytes, name)
    assert bytes(REF.serialize_cdr(back, name)) == ref_bytes


def test_a_known_twist_byte_for_byte():
    twist = m.twist(0.5, -0.25)
    ref = REF.types["geometry_msgs/msg/Twist"](
        linear=REF.types["geometry_msgs/msg/Vector3"](x=0.5, y=0.0, z=0.0),
        angular=REF.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=-0.25),
    )
    expected = bytes(REF.serialize_cdr(ref, "geometry_msgs/msg/Twist"))
    assert twist.serialize() == expected
    assert len(expected) == 4 + 6 * 8
    assert m.Twist.deserialize(expected) == twist


def test_qos_profiles_are_ros2s():
    from cyclonedds.core import Policy

    default = m.default_qos()
    assert default[Policy.Reliability].__class__ is Policy.Reliability.Reliable
    assert default[Policy.History] == Policy.History.KeepLast(10)
    assert default[Policy.Durability] == Policy.Durability.Volatile
    sensor = m.sensor_qos()
    assert sensor[Policy.Reliability] == Policy.Reliability.BestEffort
    assert sensor[Policy.History] == Policy.History.KeepLast(5)
    assert sensor[Policy.Durability] == Policy.Durability.Volatile
    for q in (default, sensor):
        assert q[Policy.DataRepresentation] == Policy.DataRepresentation(
            use_cdrv0_representation=True
        )


def test_topic_names_follow_ros2():
    assert m.dds_topic_name("/cmd_vel") == "rt/cmd_vel"
    assert m.dds_topic_name("cmd_vel", "/robot1") == "rt/robot1/cmd_vel"
    assert m.dds_topic_name("/obstacle_0/pose", "/robot1") == "rt/obstacle_0/pose"  # absolute
    assert m.dds_topic_name("pose") == "rt/pose"
    for bad, ns in [("", ""), ("/a//b", ""), ("/a/", ""), ("/0a", ""), ("/a b", ""), ("~/x", "")]:
        with pytest.raises(m.Ros2NameError, match="topic"):
            m.resolve_topic(bad, ns)
    with pytest.raises(m.Ros2NameError, match="namespace"):
        m.resolve_topic("cmd_vel", "robot1")


TOKEN = st.from_regex(r"[A-Za-z][A-Za-z0-9]{0,6}(_[A-Za-z0-9]{1,4})?", fullmatch=True)


@given(tokens=st.lists(TOKEN, min_size=1, max_size=4), ns=st.lists(TOKEN, max_size=3))
def test_resolved_names_are_absolute_and_prefixed(tokens, ns):
    namespace = "/" + "/".join(ns) if ns else ""
    relative = "/".join(tokens)
    name = m.resolve_topic(relative, namespace)
    assert name == f"{namespace}/{relative}"
    assert m.dds_topic_name(relative, namespace) == "rt" + name
    assert m.resolve_topic(name, "/elsewhere") == name


@given(yaw=st.floats(-3.14159, 3.14159), t=st.floats(0, 2e9))
def test_pose_conversions(yaw, t):
    p = m.pose_stamped(1.0, -2.0, yaw, t, "world")
    assert m.quaternion_yaw(p.pose.orientation) == pytest.approx(yaw, abs=1e-9)
    assert m.seconds(p.header.stamp) == pytest.approx(t, abs=1e-6)
    assert 0 <= p.header.stamp.nanosec < 10**9
