"""Acrobot policies from starts wider than the task's, against the reference LQR.

    python benchmarks/wide_starts.py RUNS_DIR [RUNS_DIR ...]

Each RUNS_DIR is an `emrl reproduce --out` folder (its runs/ of the acrobot) or a folder of
run folders. Every trained agent and the reference LQR (`suite.controllers`) are rolled out
from the same sets of starts, wider than the task's (both angles ~ U(-0.05, 0.05) rad,
still): each set draws `STARTS` states with both angles ~ U(-a, a) rad and both velocities
~ U(-v, v) rad/s, and a rollout succeeds by the task's rule (`suite.evaluation`: both links
within 0.2 rad of the upright for the last 2 s of 10 s). Prints, per set, the LQR's success
fraction and each group's median, minimum and maximum over its seeds.
"""

import argparse
import pathlib

import numpy as np

import suite
from emrl import run
from suite import controllers, evaluation

STARTS = 100
SEED = 20001214
SETS = {"task's (0.05 rad, still)": (0.05, 0.0), "wider (0.1 rad, 0.2 rad/s)": (0.1, 0.2),
        "widest (0.2 rad, 0.5 rad/s)": (0.2, 0.5)}


def starts(angle: float, velocity: float) -> tuple[np.ndarray, np.ndarray]:
    """`STARTS` acrobot states (qpos, qvel), the same for every policy."""
    rng = np.random.default_rng(SEED)
    return rng.uniform(-angle, angle, (STARTS, 2)), rng.uniform(-velocity, velocity,
                                                                (STARTS, 2))


def success(env, policy, qpos: np.ndarray, qvel: np.ndarray) -> float:
    """The fraction of the starts from which `policy` succeeds."""
    return float(evaluation._rollouts(env, "acrobot", policy, qpos, qvel)[1].mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=pathlib.Path)
    args = parser.parse_args()
    env = suite.load("acrobot", "balance")
    reference = controllers.reference_policy(env)
    groups: dict[str, list[pathlib.Path]] = {}
    for folder in args.folders:
        runs = folder / "runs" if (folder / "runs").is_dir() else folder
        for path in sorted(runs.glob("acrobot-*")):
            groups.setdefault(path.name.rsplit("-seed", 1)[0], []).append(path)
    print("| starts | reference LQR | " + " | ".join(f"{name}: median (min-max) over "
                                                  f"{len(paths)} seeds"
                                                  for name, paths in groups.items()) + " |")
    print("|---" * (2 + len(groups)) + "|")
    for label, (angle, velocity) in SETS.items():
        qpos, qvel = starts(angle, velocity)
        cells = [f"{success(env, reference.batch, qpos, qvel):.2f}"]
        for paths in groups.values():
            values = [success(env, run.load_agent(path).agent.deterministic_policy, qpos, qvel)
                      for path in paths]
            cells.append(f"{np.median(values):.2f} ({min(values):.2f}-{max(values):.2f})")
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
