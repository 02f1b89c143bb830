"""Pictures of a policy's episode: video, stroboscopes and time series, written to files."""

import pathlib

import numpy as np

import suite
from suite import controllers, rendering, rollout

_JOINT_NAMES = {"pendulum": ("q",), "acrobot": ("q1 (shoulder)", "q2 (elbow)")}
_STRIP_INTERVAL = {"pendulum": 0.25, "acrobot": 0.5}


def ghosts_path(strobe: pathlib.Path) -> pathlib.Path:
    """The multi-exposure picture written beside the time strip `strobe`."""
    return strobe.with_name(strobe.stem + "-ghosts" + strobe.suffix)


def write_media(env, trajectory: rollout.Trajectory, domain: str, title: str,
                video=None, strobe=None, plot=None) -> list[pathlib.Path]:
    """Writes whichever of video, stroboscopes (both styles) and plot are given a path."""
    for path in (video, strobe, plot):
        if path is not None:
            pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    written = []
    if video is not None:
        written.append(rendering.write_video(env.physics, trajectory, video))
    if strobe is not None:
        strobe = pathlib.Path(strobe)
        written.append(rendering.write_strip(env.physics, trajectory, strobe,
                                             interval=_STRIP_INTERVAL[domain], title=title))
        written.append(rendering.write_ghosts(env.physics, trajectory, ghosts_path(strobe)))
    if plot is not None:
        written.append(rendering.write_time_series(trajectory, plot, _JOINT_NAMES[domain],
                                                   title=title))
    return written


def render_policy(domain: str, task: str, policy: str = "reference", init: str | None = None,
                  seed: int = 0, video=None, strobe=None, plot=None) -> list[pathlib.Path]:
    """Runs a suite policy ("reference" or "zero") for one episode and writes its media."""
    if video is None and strobe is None and plot is None:
        raise ValueError("nothing to write: give at least one of --video, --strobe, --plot")
    task_kwargs = {"random": np.random.RandomState(seed)}
    if init is not None:
        task_kwargs["init"] = init
    try:
        env = suite.load(domain, task, task_kwargs=task_kwargs)
    except TypeError as error:
        raise ValueError(f"{domain}.{task} does not take that option ({error})") from None
    make_policy = controllers.reference_policy if policy == "reference" else controllers.zero_policy
    trajectory = rollout.rollout(env, make_policy(env))
    title = f"{domain}.{task}, {policy} policy, return {trajectory.episode_return:.1f}"
    return write_media(env, trajectory, domain, title, video, strobe, plot)
