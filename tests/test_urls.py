"""One URL registry for links, pose sources and cameras: listed, extended, hostile input refused."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.io import urls
from losavoid.perception.source import CameraError, FolderSource, open_camera
from losavoid.robot.links import LinkError, open_link, parse_link_url
from losavoid.robot.mocap import PoseSourceError, open_pose_source

BUILTIN = {
    "link": {"serial", "xbee", "udp"},
    "pose": {"udp", "natnet", "vicon", "optitrack", "qualisys", "vrpn", "mock", "replay"},
    "camera": {"usb", "video", "images"},
}


def test_losavoid_schemes_lists_every_kind_with_examples_and_help():
    res = CliRunner().invoke(app, ["schemes"])
    assert res.exit_code == 0, res.output
    for kind, names in BUILTIN.items():
        assert KIND_TITLES[kind] in res.output
        registered = {s.name for s in urls.schemes(kind)}
        assert names <= registered
        for s in urls.schemes(kind):
            assert s.example in res.output and s.help in res.output


KIND_TITLES = {kind: f"{title}:" for kind, (title, _) in urls.KINDS.items()}


@pytest.fixture
def lab_link():
    opened = []

    def open_lab(u: urls.RobotURL):
        opened.append(u)
        return ("lab link", u.host, u.port, u.options)

    def check_lab(u: urls.RobotURL):
        urls.unknown_options(u, ("channel",), LinkError)

    urls.register_scheme(
        "link", "lab", open_lab, check=check_lab, example="lab://HOST:PORT", help="our radio"
    )
    yield opened
    urls._SCHEMES["link"].pop("lab")


def test_a_lab_registers_its_own_link_in_one_call(lab_link):
    assert open_link("lab://10.1.2.3:9?channel=4") == ("lab link", "10.1.2.3", 9, {"channel": "4"})
    assert lab_link[0].url == "lab://10.1.2.3:9?channel=4"
    with pytest.raises(LinkError, match=r"lab: unknown option 'power' \(known: channel\)"):
        open_link("lab://10.1.2.3:9?power=9")
    assert "lab://HOST:PORT" in CliRunner().invoke(app, ["schemes"]).output
    with pytest.raises(LinkError, match=r"unknown scheme nope \(known: serial, xbee, udp, lab\)"):
        open_link("nope://x")


def test_register_refuses_a_kind_or_scheme_that_is_not_one():
    with pytest.raises(ValueError, match="kind: 'speaker'"):
        urls.register_scheme("speaker", "x", print, example="x://", help="")
    with pytest.raises(ValueError, match="scheme: '1abc'"):
        urls.register_scheme("link", "1abc", print, example="1abc://", help="")


@pytest.mark.parametrize(
    ("opener", "error", "url", "message"),
    [
        (open_link, LinkError, "udp://127.0.0.1:70000", "udp: bad port"),
        (open_link, LinkError, "udp://[::1", "udp://[::1: Invalid IPv6 URL"),
        (open_link, LinkError, "serial://", "serial: missing device path"),
        (open_pose_source, PoseSourceError, "udp://127.0.0.1:x", "udp: bad port"),
        (open_pose_source, PoseSourceError, "natnet://h?multicast=2", "bad multicast '2'"),
        (open_camera, CameraError, "usb://cam", "usb: bad device index"),
        (open_camera, CameraError, "images:///no/such/dir", "images: no such folder"),
        (open_camera, CameraError, "video:///no/such.mp4", "video: no such file"),
        (open_camera, CameraError, "images:///tmp?fps=nan", "images: bad fps 'nan'"),
        (open_camera, CameraError, "usb://0?fps=3", "usb: unknown option 'fps'"),
        (open_camera, CameraError, "rtsp://cam/stream", "unknown scheme rtsp"),
    ],
)
def test_bad_urls_fail_with_one_line_of_the_kinds_error(opener, error, url, message):
    with pytest.raises(error) as err:
        opener(url)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_an_images_url_opens_the_folder_at_its_frame_rate(tmp_path):
    for n in range(2):
        Image.fromarray(np.full((8, 8, 3), 40 * n, np.uint8)).save(tmp_path / f"{n}.png")
    src = open_camera(f"images://{tmp_path}?fps=5")
    assert isinstance(src, FolderSource)
    assert src.fps == 5.0
    assert src.read().image.shape == (8, 8, 3)


def test_check_url_validates_without_opening_a_device():
    u = parse_link_url("xbee:///dev/not-plugged-in?dest=broadcast")
    assert (u.scheme, u.path) == ("xbee", "/dev/not-plugged-in")
    with pytest.raises(LinkError, match="no such device /dev/not-plugged-in"):
        open_link("xbee:///dev/not-plugged-in?dest=broadcast")


@given(st.sampled_from(["link", "pose", "camera"]), st.text(max_size=60))
def test_any_text_is_split_or_refused_with_the_kinds_error(kind, text):
    error = urls.error_of(kind)
    try:
        u = urls.check_url(kind, text)
    except error as err:
        assert "\n" not in str(err)
    else:
        assert u.scheme in {s.name for s in urls.schemes(kind)}
