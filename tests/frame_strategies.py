"""Hypothesis strategies for the robot's wire messages, shared by the host and firmware tests."""

from hypothesis import strategies as st

from losavoid.robot import protocol as proto

i16 = st.integers(-32768, 32767)
u16 = st.integers(0, 65535)
u32 = st.integers(0, 2**32 - 1)
i32 = st.integers(-(2**31), 2**31 - 1)
messages = st.one_of(
    st.builds(proto.CmdVel, i16, i16, u16),
    st.builds(proto.Arm, u32),
    st.builds(proto.Estop),
    st.builds(proto.Heartbeat),
    st.builds(
        proto.Telem,
        i32,
        i32,
        i16,
        i16,
        i16,
        i16,
        st.integers(0, 3),
        st.integers(0, 5),
        u32,
        u32,
        st.tuples(*[u16] * len(proto.REASONS)),
    ),
    st.builds(proto.Imu.from_wire, u32, i32, i16, i16),
)
"""Every message type with every field over its full wire range."""
