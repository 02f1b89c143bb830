"""One training run: the loop over episodes, evaluation, the run folder and its files.

A run folder holds `config.json` (resolved config, seed, versions), `progress.csv` (one row
per episode), `agent.npz` (the agent after the last episode, written atomically) and, at the
end, the learned policy's video, stroboscopes, time series, the learning curve, and maps of
the critic's value and the actor's torque over the state plane.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import importlib.metadata
import json
import os
import pathlib
import platform
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

import suite
from emrl import npzfile
from emrl.agent import Agent, Episode
from emrl.config import AgentConfig
from suite import evaluation, rollout
from suite import progress as progress_file

PROGRESS_FIELDS = progress_file.fields(("start_angle", "critic_units", "actor_units",
                                        "critic_mc_correlation", "critic_mc_rmse",
                                        "actor_weight_ess"))
CHECKPOINT_FILES = ("config.json", "progress.csv", "agent.npz")  # a run's state, agent last
RUN_FILES = CHECKPOINT_FILES + ("policy.mp4", "strobe.png", "strobe-ghosts.png",
                                "timeseries.png", "learning_curve.png", "value_policy.png")
# The state-space slice of value_policy.png, per domain: the two state components on its axes
# (index, low, high, label); the others are held at 0.
MAP_AXES = {
    "pendulum": ((0, -np.pi, np.pi, "angle q (rad; 0 upright, +-pi hanging)"),
                 (1, -8.0, 8.0, "angular velocity (rad/s)")),
    "acrobot": ((0, -0.6, 0.6, "shoulder angle q1 (rad, from upright)"),
                (1, -1.2, 1.2, "elbow angle q2 (rad), velocities 0")),
}
LOCK_FILE = ".lock"  # held by the run that owns the folder (`folder_lock`)
AGENT_FORMAT_VERSION = 5  # 5: late_candidates in the config
AGENT_KIND = "emrl.agent"


def observation_vector(observation) -> np.ndarray:
    """A dm_control observation dict as one flat vector (angles, then velocities)."""
    return np.concatenate([np.atleast_1d(value) for value in observation.values()])


def make_env(config: AgentConfig, seed: int):
    """The training environment: the task's default initial states, seeded from the run."""
    task_kwargs = {"random": np.random.RandomState(seed)}
    if config.train_init != "default":
        task_kwargs["init"] = config.train_init
    return suite.load(config.domain, config.task, task_kwargs=task_kwargs)


def run_episode(env, agent: Agent, rng: np.random.Generator, restart: bool = False) -> Episode:
    """Control and critic learning with a fixed actor from one start (III-D 1), until the
    episode's time limit or a fall (`fall_angle`). The start is the task's next episode
    (`env.reset()`), or with `restart` a fresh start of the task's distribution put in place
    within the running episode, whose clock runs on (`restarts`)."""
    cfg = agent.config
    fallen = suite.fall_rule(cfg.domain)  # the task's fall rule, at cfg.fall_angle
    episode = Episode()
    if restart:
        with env.physics.reset_context():
            env.task.initialize_episode(env.physics)
        observation = env.task.get_observation(env.physics)
    else:
        observation = env.reset().observation
    state = observation_vector(observation)
    episode.states.append(state)
    episode.step_states.append(state)
    while True:
        action, log_density = agent.act(state, rng)  # 1-1
        reward, discount = 0.0, 1.0
        for _ in range(cfg.hold):  # 1-2, the action held for `hold` control steps
            time_step = env.step([action])
            reward += discount * time_step.reward
            discount *= cfg.gamma
            episode.step_rewards.append(time_step.reward)
            episode.step_states.append(observation_vector(time_step.observation))
            episode.terminal = fallen(episode.step_states[-1], cfg.fall_angle)
            if time_step.last() or episode.terminal:
                break
        next_state = observation_vector(time_step.observation)
        discount *= not episode.terminal  # a fall ends the episode: nothing follows
        if cfg.online_critic:
            agent.critic_step(state, action, reward, discount, next_state)  # 1-3, (13)
        episode.actions.append(action)
        episode.log_densities.append(log_density)
        episode.rewards.append(reward)
        episode.discounts.append(discount)
        episode.states.append(next_state)
        state = next_state
        if episode.terminal or time_step.last():
            episode.time_over = time_step.last()
            return episode


def run_learning_episode(env, agent: Agent, rng: np.random.Generator) -> list[Episode]:
    """One learning episode's trajectories: one from the task's start; with `restarts`, each
    fall is followed by a fresh start until the episode's time limit."""
    episodes = [run_episode(env, agent, rng)]
    while agent.config.restarts and not episodes[-1].time_over:
        episodes.append(run_episode(env, agent, rng, restart=True))
    return episodes


def package_versions() -> dict[str, str]:
    """Versions of the packages a result depends on."""
    versions = {"python": platform.python_version()}
    for name in ("emrl", "numpy", "mujoco", "dm-control"):
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "unknown"
    return versions


def save_agent(path: pathlib.Path, agent: Agent, episode: int, rng: np.random.Generator,
               env) -> None:
    """Writes the learner's full state (agent, episode counter, generator states) atomically."""
    _, keys, position, has_gauss, cached = env.task.random.get_state()
    arrays = {**agent.state_arrays(), "episode": np.array(episode),
              "rng_state": np.array(json.dumps(rng.bit_generator.state)),
              "task_random_keys": keys,
              "task_random_meta": np.array(json.dumps([position, has_gauss, cached]))}
    npzfile.save(path, arrays, AGENT_KIND, AGENT_FORMAT_VERSION)


class LoadedAgent:
    """A trained agent's deterministic policy for dm_control observations."""

    def __init__(self, agent: Agent, episode: int):
        self.agent, self.episode = agent, episode

    @property
    def config(self) -> AgentConfig:
        """The agent's config."""
        return self.agent.config

    def act(self, observation) -> np.ndarray:
        """The deterministic action Omega(x) for a dm_control observation dict; shape (1,)."""
        return self.agent.deterministic_policy(observation_vector(observation)[None])[0]


def load_agent(path) -> LoadedAgent:
    """Loads `agent.npz` (or a run folder holding one)."""
    path = pathlib.Path(path)
    if path.is_dir():
        path = path / "agent.npz"
    arrays = npzfile.load(path, AGENT_KIND, AGENT_FORMAT_VERSION, "an emrl agent")
    try:
        agent = Agent.from_state_arrays(arrays)
    except (KeyError, ValueError, np.linalg.LinAlgError) as error:
        raise ValueError(f"{path}: broken agent state ({error})") from None
    return LoadedAgent(agent, int(arrays["episode"]))


@dataclasses.dataclass(frozen=True)
class Run:
    """A finished training run: one progress row per episode, the agent, its folder if any."""

    rows: list[dict]
    agent: LoadedAgent
    folder: pathlib.Path | None

    @property
    def episodes_to_success(self) -> int | None:
        """The first episode after which the policy is solved, or None."""
        return progress_file.episodes_to_success(self.rows)


def training_start(config: AgentConfig, seed: int):
    """The generator of a run of `seed` and its training environment, seeded from it: how
    `train` starts every run."""
    rng = np.random.default_rng(seed)
    return rng, make_env(config, int(rng.integers(2**31)))


@threadpool_limits.wrap(limits=1)
def train(config: AgentConfig, seed: int, episodes: int, out: pathlib.Path | None = None,
          progress=None, media: bool = True, resume: bool = False,
          preset: str | None = None, overrides: dict | None = None) -> Run:
    """Trains to `episodes`; writes the run folder `out` if given; returns the run.

    `preset` and `overrides` (the `--set` values) are recorded in config.json beside every
    resolved value of `config`.

    `progress(row)` is called after each episode (the command line's progress bar). With
    `resume`, the learner's full state is read back from `out` and training goes on from the
    episode it holds, giving exactly the results of an uninterrupted run. NumPy's BLAS is held
    to one thread: its large products (the actor's batch fit) sum in another order with more
    threads, so the same seed gives the same run however many cores the machine has.
    """
    with folder_lock(out) if out is not None else contextlib.nullcontext():
        return _train(config, seed, episodes, out, progress, media, resume, preset, overrides)


def _train(config: AgentConfig, seed: int, episodes: int, out: pathlib.Path | None, progress,
           media: bool, resume: bool, preset: str | None, overrides: dict | None) -> Run:
    rng, env = training_start(config, seed)
    eval_env = suite.load(config.domain, config.task)
    agent, rows = restore(out, rng, env) if resume else (
        Agent(config, env.physics.torque_limit()), [])
    if out is not None and not resume:
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps(
            {"preset": preset, "overrides": dict(overrides or {}), "config": config.to_dict(),
             "seed": seed, "episodes": episodes, "versions": package_versions()}, indent=2))
    start = time.perf_counter() - (rows[-1]["wall_time"] if rows else 0.0)
    for number in range(len(rows) + 1, episodes + 1):
        trajectories = run_learning_episode(env, agent, rng)
        diagnostics = agent.learn_episode(trajectories, rng)  # III-D 2
        result = evaluation.evaluate(eval_env, config.domain, agent.deterministic_policy)
        train_return = sum(float(np.sum(part.step_rewards)) for part in trajectories)
        row = {"episode": number, "train_return": train_return,
               **progress_file.evaluation_row(result),
               "start_angle": float(trajectories[0].states[0][0]),  # the first angle's
               "critic_units": agent.critic_units,
               "actor_units": agent.actor.net.n_units, **diagnostics,
               "wall_time": time.perf_counter() - start}
        check_finite(agent, number)
        rows.append(row)
        if out is not None:  # progress first: a kill between the two redoes this episode
            progress_file.write_progress(out / "progress.csv", rows, PROGRESS_FIELDS)
            save_agent(out / "agent.npz", agent, number, rng, env)
        if progress is not None:
            progress(row)
    if out is not None and media:
        write_run_media(out, agent, rows)
    return Run(rows, LoadedAgent(agent, len(rows)), out)


class NumericalError(RuntimeError):
    """A network statistic or parameter became non-finite."""


def check_finite(agent: Agent, episode: int) -> None:
    """Raises NumericalError naming the first non-finite array of the agent's networks."""
    for name, net in agent.nets().items():
        for key, value in net.state_dict().items():
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                raise NumericalError(f"non-finite {name}/{key} after episode {episode}; "
                                     f"training stopped, the last good checkpoint is kept")


def restore(out: pathlib.Path, rng: np.random.Generator, env) -> tuple[Agent, list[dict]]:
    """The agent and progress rows of a run folder, and its generator states put into `rng`
    and `env`'s task: training goes on from there as if never stopped."""
    arrays = npzfile.load(out / "agent.npz", AGENT_KIND, AGENT_FORMAT_VERSION, "an emrl agent")
    agent = Agent.from_state_arrays(arrays)
    rng.bit_generator.state = json.loads(str(arrays["rng_state"]))
    position, has_gauss, cached = json.loads(str(arrays["task_random_meta"]))
    env.task.random.set_state(("MT19937", arrays["task_random_keys"], position, has_gauss,
                               cached))
    rows = progress_file.read_progress(out / "progress.csv")[:int(arrays["episode"])]
    return agent, rows


def resume(out: pathlib.Path, episodes: int, progress=None, media: bool = True) -> Run:
    """Continues the run in `out` to `episodes` with the config and seed it was started with."""
    if not (out / "config.json").exists() or not (out / "agent.npz").exists():
        raise ValueError(f"{out} holds no run to resume (no config.json and agent.npz)")
    config, seed = saved_config(out)
    return train(config, seed, episodes, out, progress, media, resume=True)


def saved_config(out: pathlib.Path) -> tuple[AgentConfig, int]:
    """The config and seed a run folder's run was started with (its config.json)."""
    saved = json.loads((out / "config.json").read_text())
    return AgentConfig.from_dict(saved["config"]), int(saved["seed"])


_HELD: dict[pathlib.Path, list] = {}  # folders this process holds: [open lock file, depth]


@contextlib.contextmanager
def folder_lock(folder):
    """Holds an exclusive lock on a run folder for the block (fcntl.flock of its `.lock`,
    which names the holder); the same process may nest it. Another process's lock raises
    ValueError naming that process. The kernel drops a lock when its process dies, so a
    killed run leaves none behind."""
    folder = pathlib.Path(folder).resolve()
    if folder not in _HELD:
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{folder} exists and is not a folder")
        folder.mkdir(parents=True, exist_ok=True)
        handle = open(folder / LOCK_FILE, "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(handle)
            handle.close()
            raise ValueError(f"{folder} is in use by another run ({holder}); wait for it to "
                             "end or choose another --out") from None
        handle.truncate(0)
        handle.write(f"pid {os.getpid()}: {' '.join(sys.argv)}")
        handle.flush()
        _HELD[folder] = [handle, 0]
    _HELD[folder][1] += 1
    try:
        yield
    finally:
        _HELD[folder][1] -= 1
        if not _HELD[folder][1]:
            _HELD.pop(folder)[0].close()  # closing the file releases the lock


def _holder(handle) -> str:
    """The name a lock's holder writes into its lock file just after taking the lock, read
    again for up to 0.1 s while the file is still empty (the holder between the two)."""
    for _ in range(50):
        handle.seek(0)
        holder = handle.read().strip()
        if holder:
            return holder
        time.sleep(0.002)
    return "another process"


def prepare_run_folder(out: pathlib.Path, overwrite: bool = False) -> None:
    """Creates the run folder; refuses one that holds a run unless `overwrite`."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} exists and is not a folder")
    if out.is_dir() and any((out / name).exists() for name in CHECKPOINT_FILES):
        if not overwrite:
            raise ValueError(f"{out} already holds a run; choose another --out or pass "
                             "--overwrite")
        for name in RUN_FILES:
            (out / name).unlink(missing_ok=True)
    make_writable_folder(out)


def make_writable_folder(folder: pathlib.Path) -> None:
    """Creates `folder` (and its parents); raises OSError if a file cannot be written in it."""
    folder.mkdir(parents=True, exist_ok=True)
    probe = folder / ".write-test"
    probe.write_text("")
    probe.unlink()


def evaluate_run(path) -> dict[str, float]:
    """The success figures of a saved agent's deterministic actor (see suite.evaluation); those
    from hanging still only for the pendulum."""
    loaded = load_agent(path)
    cfg = loaded.config
    env = suite.load(cfg.domain, cfg.task)
    result = evaluation.evaluate(env, cfg.domain, loaded.agent.deterministic_policy)
    figures = {"episode": loaded.episode, "solved": result.solved,
               "success_fraction": result.success_fraction, "mean_return": result.mean_return}
    if evaluation.starts_hanging(cfg.domain):
        figures.update(hanging_success=result.hanging_success,
                       hanging_return=result.hanging_return, swingup_time=result.swingup_time)
    return figures


def write_video(path, video: pathlib.Path) -> pathlib.Path:
    """Renders a saved agent's episode that a run shows (suite.evaluation.shown_episode)."""
    from suite import rendering

    loaded = load_agent(path)
    env, trajectory = evaluation.shown_episode(loaded.config.domain, loaded.config.task,
                                               loaded.agent.deterministic_policy)
    return rendering.write_video(env.physics, trajectory, video)


def value_policy_slice(agent: Agent, domain: str,
                       points: int = 101) -> tuple[np.ndarray, ...]:
    """The critic's value and the deterministic torque on the slice MAP_AXES[domain]:
    (xs, ys, value (len(ys), len(xs)), torque)."""
    (i, x_low, x_high, _), (j, y_low, y_high, _) = MAP_AXES[domain]
    xs, ys = np.linspace(x_low, x_high, points), np.linspace(y_low, y_high, points)
    grid_x, grid_y = np.meshgrid(xs, ys)
    states = np.zeros((grid_x.size, len(agent.config.state_scale)))
    states[:, i], states[:, j] = grid_x.ravel(), grid_y.ravel()
    shape = grid_x.shape
    return (xs, ys, agent.value(states).reshape(shape),
            agent.deterministic_policy(states)[:, 0].reshape(shape))


def write_run_media(out: pathlib.Path, agent: Agent, rows: list[dict]) -> list[pathlib.Path]:
    """The learned policy's video, stroboscopes and time series, the learning curve, and the
    value and policy maps."""
    from suite import plots
    from suite import rendering

    cfg = agent.config
    env, trajectory = evaluation.shown_episode(cfg.domain, cfg.task, agent.deterministic_policy)
    title = (f"{cfg.domain}.{cfg.task}, {cfg.actor} actor after {len(rows)} episodes, "
             f"return {trajectory.episode_return:.1f}")
    written = rendering.write_media(env, trajectory, cfg.domain, title, video=out / "policy.mp4",
                                strobe=out / "strobe.png", plot=out / "timeseries.png")
    written.append(plots.learning_curve(rows, out / "learning_curve.png", title=f"{cfg.domain}."
                                        f"{cfg.task}, {cfg.actor} actor, {cfg.critic} critic"))
    (i, *_, x_label), (j, *_, y_label) = MAP_AXES[cfg.domain]
    path = rollout.observation_vector(trajectory.qpos, trajectory.qvel)[:, [i, j]]
    written.append(plots.state_maps(*value_policy_slice(agent, cfg.domain),
                                    out / "value_policy.png", (x_label, y_label),
                                    agent.torque_limit, trajectory=path, title=title))
    return written

