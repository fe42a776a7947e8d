"""``losavoid swarm run --animate/--mcap``: every robot in the animation and in Foxglove, and
the obstacles where the world's loop had them."""

from __future__ import annotations

import json

import numpy as np
from mcap.reader import make_reader
from PIL import Image
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.swarm.kernel import swarm_kernel
from losavoid.swarm.spec import world_from_dict
from losavoid.swarm.tracks import obstacle_track
from losavoid.swarm.world import SwarmResult, new_work, world_arrays

runner = CliRunner()

WORLD = """\
name: moving
duration: 6
robots:
  pattern: {kind: circle_swap, n: 3, radius: 2.0}
obstacles:
  - {start: {x: -3.0, y: 3.0}, radius: 0.2, velocity: {x: 0.4, y: -0.1}}
  - {start: {x: 3.0, y: -3.0}, radius: 0.3, kind: schedule, schedule_times: [0.0, 2.0],
     schedule_velocities: [[0.0, 0.5], [-0.5, 0.0]]}
"""


def _world():
    import yaml

    return world_from_dict(yaml.safe_load(WORLD))


def test_the_replayed_obstacles_are_where_the_worlds_loop_had_them():
    world = _world()
    wa = world_arrays(world, seed=1)
    work = new_work(wa)
    st = wa.settings
    traj = np.zeros((st.steps + 1, wa.n, 4))
    swarm_kernel(st, wa.rec, wa.limits, wa.gains, wa.robots, wa.obstacles, wa.walls, work,
                 traj, 1)  # fmt: skip
    result = SwarmResult(world, 1, None, {}, traj, 1, wa, work.pose.copy())
    track = obstacle_track(result)
    assert track.shape == (st.steps + 1, 2, 2)
    assert np.array_equal(track[-1], work.obs[0, :2])  # the very same steps, bit for bit
    assert np.allclose(track[0], [[-3.0, 3.0], [3.0, -3.0]])
    k = round(2.0 / st.dt)  # the schedule turns at t = 2 s
    assert np.allclose(track[k, 1], [3.0, -3.0 + 0.5 * 2.0])
    assert np.allclose(track[-1, 0], [-3.0 + 0.4 * 6.0, 3.0 - 0.1 * 6.0])


def test_run_writes_an_animation_and_a_foxglove_file_of_every_robot(tmp_path):
    world = tmp_path / "moving.yaml"
    world.write_text(WORLD)
    out, mcap = tmp_path / "run", tmp_path / "views" / "moving.mcap"
    res = runner.invoke(
        app, ["swarm", "run", str(world), "--out", str(out), "--animate", "--mcap", str(mcap)]
    )
    assert res.exit_code == 0, res.output
    assert {"world.gif", "world.png", "summary.json"} <= {p.name for p in out.iterdir()}
    gif = Image.open(out / "world.gif")
    assert gif.n_frames > 10 and gif.size[0] >= 400
    counts: dict[str, int] = {}
    states = []
    with open(mcap, "rb") as f:
        reader = make_reader(f)
        for _, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/swarm/state":
                states.append(json.loads(message.data))
    rows = 6 / 0.05 / 4 + 1  # duration / dt / the default --every, and t = 0
    assert counts["/swarm/robots"] == counts["/swarm/obstacles"] == counts["/swarm/state"] == rows
    assert 1 <= counts["/swarm/static"] <= 7  # re-sent every second of world time
    assert {m["robots"] for m in states} == {3} and states[-1]["t"] == 6.0
    assert max(m["avoiding"] for m in states) >= 1  # a swap of 3: someone gives way
    assert not list(tmp_path.glob("views/.*"))  # no temporary file left beside it
    assert str(mcap) in res.output.replace("\n", "")  # the console wraps long paths


def test_a_bad_animation_or_mcap_target_fails_before_the_run(tmp_path):
    world = tmp_path / "moving.yaml"
    world.write_text(WORLD)
    folder = tmp_path / "a-folder"
    folder.mkdir()
    res = runner.invoke(
        app, ["swarm", "run", str(world), "--out", str(tmp_path / "r"), "--mcap", str(folder)]
    )
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert not (tmp_path / "r").exists()
