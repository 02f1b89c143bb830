"""Stable-Baselines3's SAC on the suite's tasks, scored exactly as the EM learner is.

Each run trains SAC through the gymnasium interface (`suite.gym`) from the `emrl` preset's
training starts (the acrobot's: a fresh start after each fall, as its `restarts`; a fall is a
terminal state), evaluates SAC's deterministic policy after every episode (the task's time
limit of steps, 700 or 1000) with `suite.evaluation` (the same fixed starts and success rule as
`emrl train`), and writes
OUT/DOMAIN-TASK-sac-seedS/progress.csv with the columns of `suite.progress`. With `--compare
DIR`, the runs of an `emrl reproduce --out DIR` of the same tasks and seeds go in the table too.
Needs the baselines extra (`pip install -e ".[baselines]"`).

    emrl reproduce --presets emrl --seeds 5 --first-seed 500 --no-figures --out runs/em
    python baselines/sac.py --seeds 5 --first-seed 500 --out runs/sac --compare runs/em
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import pathlib
import time

import gymnasium
import numpy as np

from emrl import presets
from suite import progress as progress_file

SAC_COLUMNS = progress_file.fields()


@dataclasses.dataclass(frozen=True)
class Args:
    """One SAC run's settings."""

    domain: str
    """the suite's domain, e.g. pendulum"""
    task: str
    """its task, e.g. swingup"""
    seed: int
    """seeds SAC (networks, replay sampling) and the training starts"""
    episodes: int = 40
    """episodes to train, each the task's full time limit"""
    learning_rate: float = 1e-3
    """Adam's step size for actor, critics and temperature"""
    learning_starts: int = 1000
    """uniform random actions before the first gradient step"""

    @property
    def name(self) -> str:
        """The run folder's name."""
        return f"{self.domain}-{self.task}-sac-seed{self.seed}"


class Restarts(gymnasium.Wrapper):
    """Ends an episode, terminal, when the task's fall rule holds, so that the next one starts
    afresh: the emrl preset's `restarts` at its `fall_angle`."""

    def __init__(self, env: gymnasium.Env, fallen, angle: float):
        super().__init__(env)
        self.fallen, self.angle = fallen, angle

    def step(self, action):
        """The task's step, terminated at a fall."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        return (observation, reward, terminated or self.fallen(observation, self.angle),
                truncated, info)


def train_sac(args: Args, out: pathlib.Path) -> pathlib.Path:
    """Trains one SAC run into `out/args.name`; returns the folder."""
    import torch
    from gymnasium.wrappers import RescaleAction
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    import suite
    import suite.gym
    from suite import evaluation, rollout

    torch.set_num_threads(1)  # one core per run, as emrl's workers
    folder = out / args.name
    folder.mkdir(parents=True, exist_ok=True)
    preset = presets.preset(args.domain, args.task, "emrl")
    init = preset.train_init
    env = suite.gym.make(args.domain, args.task, **({} if init == "default" else {"init": init}))
    limit = float(env.action_space.high[0])
    if preset.restarts:
        env = Restarts(env, suite.fall_rule(args.domain), preset.fall_angle)
    env = RescaleAction(env, -1.0, 1.0)  # SAC's squashed actions, as SB3 advises
    eval_env = suite.load(args.domain, args.task)
    steps = rollout.episode_steps(eval_env)  # an "episode": the task's time limit of steps
    (folder / "config.json").write_text(json.dumps(
        {**dataclasses.asdict(args), "train_init": init, "restarts": preset.restarts,
         "fall_angle": preset.fall_angle, "torch": torch.__version__}, indent=2))

    def policy(states: np.ndarray) -> np.ndarray:
        return model.predict(states, deterministic=True)[0] * limit

    rows, start = [], time.perf_counter()

    class EveryEpisode(BaseCallback):
        """Evaluates and writes a progress row after each `steps` steps of training."""

        episode_return = 0.0

        def _on_step(self) -> bool:
            self.episode_return += float(self.locals["rewards"][0])
            if self.num_timesteps % steps == 0:
                result = evaluation.evaluate(eval_env, args.domain, policy)
                rows.append({"episode": len(rows) + 1, "train_return": self.episode_return,
                             **progress_file.evaluation_row(result),
                             "wall_time": time.perf_counter() - start})
                progress_file.write_progress(folder / "progress.csv", rows, SAC_COLUMNS)
                self.episode_return = 0.0
            return True

    model = SAC("MlpPolicy", env, learning_rate=args.learning_rate,
                learning_starts=args.learning_starts, seed=args.seed, device="cpu", verbose=0)
    model.learn(total_timesteps=args.episodes * steps, callback=EveryEpisode())
    return folder


def _train_in(item: tuple[Args, pathlib.Path]) -> str:
    args, out = item
    train_sac(args, out)
    return args.name


def summary_row(label: str, runs: list[list[dict]]) -> str:
    """One table row: episodes to success, solved within the runs' episodes, steadiness,
    swing-up, cost per episode."""
    stats = progress_file.summarize(runs)
    found = [e for e in stats["episodes_to_success"] if e is not None]
    spread = f"{min(found)}-{max(found)}" if found else "-"
    swingup = stats["median_swingup_time"]  # nan: the acrobot
    return (f"| {label} | {progress_file.format_episodes(stats['median'])} ({spread}) | "
            f"{len(found)} / {len(runs)} within {min(len(rows) for rows in runs)} | "
            f"{stats['mean_last_success']:.2f} | "
            f"{'-' if np.isnan(swingup) else f'{swingup:.2f}'} | "
            f"{stats['wall_time_per_episode']:.2f} |")


def table(groups: dict[str, list[list[dict]]]) -> str:
    """The Markdown table of every group (label -> each seed's progress rows)."""
    lines = ["| learner | episodes to success: median (range) | solved | mean success, last "
             "10 episodes | final swing-up from hanging still, median (s) | wall time per "
             "episode (s) |", "|---|---|---|---|---|---|"]
    return "\n".join(lines + [summary_row(label, runs) for label, runs in groups.items()])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", default="pendulum/swingup,acrobot/balance",
                        help="comma-separated DOMAIN/TASK")
    parser.add_argument("--seeds", type=int, default=5, help="seeds per task")
    parser.add_argument("--first-seed", type=int, default=500,
                        help="the first seed (500 and up: never used to choose a value)")
    parser.add_argument("--episodes", type=int, default=40, help="episodes per run")
    parser.add_argument("--workers", type=int, default=2, help="runs at once")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/sac"))
    parser.add_argument("--compare", type=pathlib.Path,
                        help="an emrl reproduce --out folder of the same tasks and seeds")
    parser.add_argument("--report-only", action="store_true",
                        help="read the runs in --out, train none")
    options = parser.parse_args(argv)
    import suite

    tasks = suite.parse_tasks(options.tasks)
    seeds = range(options.first_seed, options.first_seed + options.seeds)
    jobs = [Args(domain, task, seed, options.episodes) for domain, task in tasks for seed in seeds]
    todo = [job for job in jobs if options.report_only is False and not _finished(
        options.out / job.name, options.episodes)]
    if todo:
        context = multiprocessing.get_context("spawn")
        with context.Pool(options.workers) as pool:
            for number, name in enumerate(pool.imap_unordered(
                    _train_in, [(job, options.out) for job in todo]), 1):
                print(f"[{number}/{len(todo)}] {name}", flush=True)
    for domain, task in tasks:
        groups = {"SAC (Stable-Baselines3)": [progress_file.read_progress(
            options.out / Args(domain, task, seed).name / "progress.csv") for seed in seeds]}
        if options.compare:
            groups["emrl preset (on-line EM)"] = [progress_file.read_progress(
                options.compare / "runs" / f"{domain}-{task}-emrl-seed{seed}" / "progress.csv")
                for seed in seeds]
        print(f"\n{domain}.{task}, seeds {seeds.start}-{seeds.stop - 1}\n")
        print(table(groups))


def _finished(folder: pathlib.Path, episodes: int) -> bool:
    path = folder / "progress.csv"
    return path.exists() and len(progress_file.read_progress(path)) >= episodes


if __name__ == "__main__":
    main()
