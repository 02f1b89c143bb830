"""Headless rendering: MP4 videos, stroboscope pictures and time-series plots of an episode."""

import os
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mediapy  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from suite._gl import HELP, RenderingError  # noqa: E402
from suite.common import wrap_angle  # noqa: E402
from suite.evaluation import SUCCESS_ANGLE  # noqa: E402
from suite import controllers  # noqa: E402
from suite.rollout import Trajectory, rollout  # noqa: E402

_CAMERA = "front"
_HEIGHT, _WIDTH = 480, 640  # even sizes give yuv420p video
_GHOST_ALPHA = (0.12, 0.9)  # alpha of the earliest and the latest ghost


def _renderer(physics, height: int, width: int) -> mujoco.Renderer:
    """Returns a MuJoCo renderer, or raises RenderingError that names the fixes."""
    try:
        return mujoco.Renderer(physics.model.ptr, height, width, max_geom=20_000)
    except Exception as error:  # the GL bindings raise many kinds; all mean the same here
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        raise RenderingError(f"cannot render with MUJOCO_GL={backend} "
                             f"({type(error).__name__}: {error}). {HELP}") from error


def _set_state(physics, qpos: np.ndarray, data: mujoco.MjData | None = None) -> mujoco.MjData:
    """Puts `qpos` into `data` (default: the physics' own) and updates its kinematics."""
    data = physics.data.ptr if data is None else data
    data.qpos[:] = qpos
    mujoco.mj_kinematics(physics.model.ptr, data)
    return data


def save_figure(figure, path) -> pathlib.Path:
    """Lays out, writes and closes a matplotlib figure; returns the path."""
    figure.tight_layout()
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def frame_indices(trajectory: Trajectory, interval: float) -> np.ndarray:
    """Indices of the states at t = 0, interval, 2 interval, ... within the trajectory."""
    dt = float(np.median(np.diff(trajectory.times)))
    stride = max(1, int(round(interval / dt)))
    return np.arange(0, len(trajectory.times), stride)


def render_frames(physics, trajectory: Trajectory, indices, height: int = _HEIGHT,
                  width: int = _WIDTH, camera: str = _CAMERA) -> np.ndarray:
    """Renders the states at `indices` as an array (n, height, width, 3) of uint8."""
    saved = physics.data.qpos.copy()
    with _renderer(physics, height, width) as renderer:
        frames = []
        for index in indices:
            renderer.update_scene(_set_state(physics, trajectory.qpos[index]), camera=camera)
            frames.append(renderer.render())
    _set_state(physics, saved)
    return np.stack(frames)


def write_video(physics, trajectory: Trajectory, path, fps: int = 25, height: int = _HEIGHT,
                width: int = _WIDTH) -> pathlib.Path:
    """Writes the trajectory as an MP4 at its real speed; returns the path."""
    import imageio_ffmpeg

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    frames = render_frames(physics, trajectory, frame_indices(trajectory, 1.0 / fps), height, width)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(path, frames, fps=fps)
    return path


def render_ghosts(physics, trajectory: Trajectory, n_poses: int = 16, height: int = _HEIGHT,
                  width: int = _WIDTH, colours=None) -> np.ndarray:
    """Multi-exposure image: `n_poses` evenly spaced poses, earlier ones fainter ghosts, each
    pose's links tinted by its time with the colour map `colours` (default: the links' own)."""
    indices = np.unique(np.linspace(0, len(trajectory.times) - 1, n_poses).round().astype(int))
    model = physics.model.ptr
    ghost = mujoco.MjData(model)
    option, perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
    saved = physics.data.qpos.copy()
    times = trajectory.times[indices] - trajectory.times[0]
    tint = (lambda k: colours(times[k] / max(times[-1], 1e-9))[:3]) if colours else None
    with _renderer(physics, height, width) as renderer:
        renderer.update_scene(_set_state(physics, trajectory.qpos[indices[-1]]), camera=_CAMERA,
                              scene_option=option)
        scene = renderer.scene
        if tint:
            for k in range(scene.ngeom):
                if scene.geoms[k].category == mujoco.mjtCatBit.mjCAT_DYNAMIC:
                    scene.geoms[k].rgba[:3] = tint(len(indices) - 1)
        alphas = np.linspace(*_GHOST_ALPHA, len(indices))
        for number, (index, alpha) in enumerate(zip(indices[:-1], alphas[:-1])):
            first = scene.ngeom
            mujoco.mjv_addGeoms(model, _set_state(physics, trajectory.qpos[index], ghost), option,
                                perturb, mujoco.mjtCatBit.mjCAT_DYNAMIC, scene)
            for k in range(first, scene.ngeom):
                scene.geoms[k].rgba[3] = alpha
                if tint:
                    scene.geoms[k].rgba[:3] = tint(number)
        image = renderer.render()
    _set_state(physics, saved)
    return image


def write_ghosts(physics, trajectory: Trajectory, path, n_poses: int = 16,
                 title: str = "") -> pathlib.Path:
    """Writes the multi-exposure stroboscope PNG, poses coloured by time with its scale."""
    colours = plt.get_cmap("viridis")
    image = render_ghosts(physics, trajectory, n_poses, colours=colours)
    figure, axis = plt.subplots(figsize=(6.4, 5.2))
    axis.imshow(image)
    axis.axis("off")
    duration = trajectory.times[-1] - trajectory.times[0]
    scale = plt.cm.ScalarMappable(plt.Normalize(0.0, duration), colours)
    figure.colorbar(scale, ax=axis, label="time of the pose (s); earlier poses fainter",
                    fraction=0.04, pad=0.02)
    if title:
        axis.set_title(title, fontsize="medium")
    return save_figure(figure, path)


def write_strip(physics, trajectory: Trajectory, path, interval: float = 0.25,
                per_row: int = 10, title: str = "") -> pathlib.Path:
    """Writes the time strip of the paper's Fig. 1 and 3: poses left to right, labelled, seen
    by the model's camera "strip" where it has one (else "front")."""
    indices = frame_indices(trajectory, interval)
    has_strip = mujoco.mj_name2id(physics.model.ptr, mujoco.mjtObj.mjOBJ_CAMERA, "strip") >= 0
    frames = render_frames(physics, trajectory, indices, height=240, width=240,
                           camera="strip" if has_strip else _CAMERA)
    rows = int(np.ceil(len(indices) / per_row))
    figure, axes = plt.subplots(rows, per_row, figsize=(1.4 * per_row, 1.6 * rows + 0.4),
                                squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, frame, index in zip(axes.flat, frames, indices):
        ax.imshow(frame)
        ax.set_title(f"{trajectory.times[index] - trajectory.times[0]:.2f} s", fontsize=8)
    if title:
        figure.suptitle(title)
    return save_figure(figure, path)


def write_time_series(trajectory: Trajectory, path, joint_names, torque_limit: float,
                      band: float, title: str = "") -> pathlib.Path:
    """Writes joint angles (from the upright, wrapped: a jump at +-pi is not drawn) and the
    control signal against time, like the paper's Fig. 4, with the success band of the
    first angle (+-`band` rad) and the torque limits."""
    times = trajectory.times - trajectory.times[0]
    figure, (ax_angle, ax_control) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    ax_angle.axhspan(-band, band, color="C2", alpha=0.2, lw=0,
                     label=f"success band, |{joint_names[0].split()[0]}| <= {band:g} rad")
    styles = ("-", "--", ":")
    for k, name in enumerate(joint_names):
        angle = wrap_angle(trajectory.qpos[:, k])
        angle[1:][np.abs(np.diff(angle)) > np.pi] = np.nan  # the wrap, not a motion
        ax_angle.plot(times, angle, styles[k % 3], color=f"C{k}", label=name)
    ax_angle.axhline(0.0, color="0.5", lw=0.8, label="upright")
    ax_angle.set_ylabel("angle from upright (rad)")
    if np.nanmax(np.abs(wrap_angle(trajectory.qpos))) > np.pi / 2:  # a swing: the circle
        ax_angle.set_ylim(-np.pi - 0.2, np.pi + 0.2)
    ax_angle.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    ax_control.plot(times[1:], trajectory.actions[:, 0], "-", color="k", label="torque u")
    for sign in (1, -1):
        ax_control.axhline(sign * torque_limit, color="C3", ls="--", lw=1,
                           label=f"limits +-{torque_limit:g} N m" if sign > 0 else None)
    ax_control.set_ylabel("control u (N m)")
    ax_control.set_xlabel("time (s)")
    ax_control.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    if title:
        figure.suptitle(title, fontsize="medium")  # over the legends too: a run's title is long
    return save_figure(figure, path)


# ----------------------------------------------------------------- an episode's media
_JOINT_NAMES = {"pendulum": ("q",), "acrobot": ("q1 (shoulder)", "q2 (elbow)")}
_STRIP_INTERVAL = {"pendulum": 0.25, "acrobot": 0.5}


def ghosts_path(strobe: pathlib.Path) -> pathlib.Path:
    """The multi-exposure picture written beside the time strip `strobe`."""
    return strobe.with_name(strobe.stem + "-ghosts" + strobe.suffix)


def write_media(env, trajectory: Trajectory, domain: str, title: str,
                video=None, strobe=None, plot=None) -> list[pathlib.Path]:
    """Writes whichever of video, stroboscopes (both styles) and plot are given a path."""
    for path in (video, strobe, plot):
        if path is not None:
            pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    written = []
    if video is not None:
        written.append(write_video(env.physics, trajectory, video))
    if strobe is not None:
        strobe = pathlib.Path(strobe)
        written.append(write_strip(env.physics, trajectory, strobe,
                                   interval=_STRIP_INTERVAL[domain], title=title))
        written.append(write_ghosts(env.physics, trajectory, ghosts_path(strobe), title=title))
    if plot is not None:
        written.append(write_time_series(trajectory, plot, _JOINT_NAMES[domain],
                                         env.physics.torque_limit(), SUCCESS_ANGLE, title))
    return written


def render_policy(domain: str, task: str, policy="reference", init: str | None = None,
                  state=None, seed: int = 0, video=None, strobe=None, plot=None,
                  name: str | None = None) -> list[pathlib.Path]:
    """Runs a policy for one episode and writes its media.

    `policy` is "reference", "zero", or a function from a dm_control observation to an action
    (a trained agent's `act`), named `name` in the titles. The episode starts where the task
    puts it (seeded by `seed`; `init` is the pendulum's), or at `state`: the angles, then the
    velocities.
    """
    if video is None and strobe is None and plot is None:
        raise ValueError("nothing to write: give at least one of --video, --strobe, --plot")
    import suite  # the package's tasks; suite/__init__ does not import this module

    task_kwargs = {"random": np.random.RandomState(seed)}
    if init is not None:
        task_kwargs["init"] = init
    try:
        env = suite.load(domain, task, task_kwargs=task_kwargs)
    except TypeError as error:
        raise ValueError(f"{domain}.{task} does not take that option ({error})") from None
    start = None
    if state is not None:
        state, size = np.asarray(state, float), env.physics.model.nq
        if state.shape != (2 * size,):
            raise ValueError(f"a {domain} state has {2 * size} values (angles, then "
                             f"velocities); got {state.size}")
        start = (state[:size], state[size:])
    if callable(policy):
        act, name = policy, name or "trained policy"
    else:
        make = {"reference": controllers.reference_policy, "zero": controllers.zero_policy}
        act, name = make[policy](env), name or f"{policy} policy"
    trajectory = rollout(env, act, start=start)
    title = f"{domain}.{task}, {name}, return {trajectory.episode_return:.1f}"
    return write_media(env, trajectory, domain, title, video, strobe, plot)
