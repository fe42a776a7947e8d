"""`robot --ros2 URL`: one ros2:// URL of the scheme registry names the ROS 2 topics and domain."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.io import urls
from losavoid.robot.ros2_settings import Ros2Settings, Ros2UrlError


def settings(url: str) -> Ros2Settings:
    return urls.open_url("ros2", url)


def test_the_bare_url_is_every_default():
    assert settings("ros2://") == Ros2Settings()


def test_every_part_of_the_url_lands_in_its_setting():
    s = settings(
        "ros2://localhost/robot_0?domain=7&cmd=cmd_vel&pose=/odom&kind=odom&stamped=1"
        "&frame=odom&obstacles=/a/pose,/b/pose"
    )
    assert s == Ros2Settings(
        cmd_topic="cmd_vel",
        pose_topic="/odom",
        obstacle_topics=("/a/pose", "/b/pose"),
        pose_kind="odom",
        stamped=True,
        frame_id="odom",
        domain_id=7,
        namespace="/robot_0",
        localhost=True,
    )
    assert settings("ros2:///robot_0").localhost is False  # no host: default discovery
    assert settings("ros2:///robot_0/").namespace == "/robot_0"


@pytest.mark.parametrize(
    ("url", "named"),
    [
        ("ros2://robot.lab", "host 'robot.lab'"),
        ("ros2://localhost:7400", "host 'localhost:7400'"),
        ("ros2://?domain=233", "domain='233'"),
        ("ros2://?domain=-1", "domain='-1'"),
        ("ros2://?domain=seven", "domain='seven'"),
        ("ros2://?kind=imu", "kind='imu'"),
        ("ros2://?stamped=maybe", "stamped='maybe'"),
        ("ros2://?frame=/world", "frame='/world'"),
        ("ros2://?obstacles=/a,,/b", "obstacles='/a,,/b'"),
        ("ros2://?pose_topic=/x", "unknown option 'pose_topic'"),
        ("udp://127.0.0.1:9", "unknown scheme"),
    ],
)
def test_a_bad_url_is_one_line_naming_the_part(url, named):
    with pytest.raises(Ros2UrlError, match=None) as err:
        settings(url)
    message = str(err.value)
    assert named in message and "\n" not in message


def test_the_scheme_is_listed_with_its_help():
    text = urls.listing()
    assert "ROS 2 graph (robot --ros2):" in text and "ros2://localhost/NS?domain=N" in text


@given(st.text(max_size=60))
def test_any_text_is_settings_or_one_clear_error(tail):
    try:
        s = settings("ros2://" + tail)
    except Ros2UrlError as err:
        assert "\n" not in str(err)
    else:
        assert isinstance(s, Ros2Settings)
        assert s.pose_kind in ("pose", "odom")
        assert s.domain_id is None or 0 <= s.domain_id <= 232


@given(st.integers(0, 232), st.booleans(), st.sampled_from(["pose", "odom"]))
def test_domain_stamped_and_kind_round_trip(domain, stamped, kind):
    s = settings(f"ros2://?domain={domain}&stamped={int(stamped)}&kind={kind}")
    assert (s.domain_id, s.stamped, s.pose_kind) == (domain, stamped, kind)
