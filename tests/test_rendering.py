"""Headless rendering: frames, video, stroboscopes, plots, the `emrl render` command."""

import os
import subprocess
import sys

import matplotlib
import mediapy
import numpy as np
import pytest

import suite
from emrl import cli
from suite import controllers, rendering, rollout


@pytest.fixture(scope="module")
def swingup():
    env = suite.load("pendulum", "swingup", task_kwargs={"init": "bottom"})
    return env, rollout.rollout(env, controllers.reference_policy(env))


def test_frames_are_not_blank_and_follow_the_state(swingup):
    env, trajectory = swingup
    frames = rendering.render_frames(env.physics, trajectory, [0, 350], height=120, width=160)
    assert frames.shape == (2, 120, 160, 3) and frames.dtype == np.uint8
    for frame in frames:
        assert frame.std() > 10  # a scene, not one flat colour
    # Hanging at t = 0, upright at t = 3.5 s: the red bob is low, then high.
    red = [(f[..., 0] > 150) & (f[..., 1] < 110) & (f[..., 2] < 100) for f in frames]
    rows = [np.flatnonzero(mask.any(axis=1)).mean() for mask in red]
    assert rows[0] > 70 > 50 > rows[1]


def test_video_has_one_frame_per_25th_of_a_second(swingup, tmp_path):
    env, trajectory = swingup
    path = rendering.write_video(env.physics, trajectory, tmp_path / "swingup.mp4", fps=25,
                                 height=96, width=128)
    video = mediapy.read_video(path)
    assert video.shape[0] == 7 * 25 + 1  # t = 0, 0.04, ..., 7.0
    assert video.shape[1:3] == (96, 128)
    assert video.metadata.fps == pytest.approx(25)


def test_ghosts_show_more_than_one_pose(swingup):
    env, trajectory = swingup
    single = rendering.render_ghosts(env.physics, trajectory, n_poses=1, height=120, width=160)
    many = rendering.render_ghosts(env.physics, trajectory, n_poses=12, height=120, width=160)
    changed = np.abs(many.astype(int) - single.astype(int)).sum(axis=2) > 30
    assert changed.mean() > 0.005


def test_ghosts_are_tinted_by_time(swingup):
    """With a colour map, a pose takes the map's colour at its time: the single pose, at
    t = 0, turns viridis' purple, where the untinted rod is blue."""
    env, trajectory = swingup
    plain = rendering.render_ghosts(env.physics, trajectory, n_poses=1, height=120, width=160)
    tinted = rendering.render_ghosts(env.physics, trajectory, n_poses=1, height=120, width=160,
                                     colours=matplotlib.colormaps["viridis"])
    link = np.abs(tinted.astype(int) - plain.astype(int)).sum(axis=2) > 60
    assert link.mean() > 0.002
    red, green, blue = tinted[link].astype(float).mean(axis=0)
    assert red > green and blue > green  # viridis(0) is purple: (68, 1, 84)


def test_strip_and_time_series_are_written(swingup, tmp_path):
    env, trajectory = swingup
    strip = mediapy.read_image(rendering.write_strip(env.physics, trajectory, tmp_path / "s.png"))
    plot = mediapy.read_image(rendering.write_time_series(trajectory, tmp_path / "t.png", ["q"],
                                                          torque_limit=5.0, band=0.2))
    assert strip.shape[1] > strip.shape[0] and strip.std() > 10
    assert plot.std() > 10


def test_cli_render_writes_the_files_and_prints_their_paths(tmp_path, capsys):
    video, strobe, plot = tmp_path / "a.mp4", tmp_path / "b.png", tmp_path / "c.png"
    code = cli.main(["render", "acrobot", "balance", "--policy", "zero", "--video", str(video),
                     "--strobe", str(strobe), "--plot", str(plot)])
    assert code == 0
    printed = capsys.readouterr().out.split()
    ghosts = tmp_path / "b-ghosts.png"
    assert printed == [str(video), str(strobe), str(ghosts), str(plot)]
    for path in (video, strobe, ghosts, plot):
        assert path.stat().st_size > 1000


def test_cli_render_bad_input_is_one_line_with_exit_code_2(tmp_path, capsys):
    assert cli.main(["render", "pendulum", "swingup", "--init", "sideways",
                     "--plot", str(tmp_path / "x.png")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "init must be one of" in error
    assert cli.main(["render", "pendulum", "swingup"]) == 2
    assert "nothing to write" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_osmesa_backend_renders_or_names_the_fix(tmp_path):
    """With MUJOCO_GL=osmesa, OSMesa renders if installed; otherwise the error says the fix."""
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    plot = tmp_path / "osmesa.png"
    result = subprocess.run([sys.executable, "-m", "emrl.cli", "render", "pendulum", "swingup",
                             "--strobe", str(plot)], env=env, capture_output=True, text=True)
    if result.returncode == 0:
        assert plot.stat().st_size > 1000
    else:
        assert result.returncode == 2, result.stderr
        assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
        assert "MUJOCO_GL=osmesa" in result.stderr and "libosmesa6" in result.stderr
        assert "MUJOCO_GL=egl" in result.stderr
        assert not plot.exists()
