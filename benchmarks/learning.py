"""Episodes-to-success over seeds, per task, actor and critic, next to the paper's numbers.

    python benchmarks/learning.py [--seeds 10] [--episodes 40] [--workers 2]
        [--tasks pendulum/swingup,acrobot/balance] [--actors softmax,gradient]
        [--critics best,faithful] [--out runs/learning]

Each (task, actor, critic, seed) is a run folder under --out, trained by the same code path as
`emrl train` (without media); a finished run is read back, not redone. Success is defined once,
in emrl/evaluation.py. Seeds are first-seed .. first-seed + N - 1.

Columns: median and interquartile range of episodes-to-success ("never" = not within the
budget), seeds solved, median final and best success fraction over the 30 starts, median
first episode with success fraction >= 0.5, the fraction of seeds whose last five policies
succeed from hanging still, the paper's episodes, and the mean wall time of a run.
"""

import argparse
import itertools
import multiprocessing
import pathlib

import numpy as np

from emrl import config, run

PAPER = {("pendulum/swingup", "softmax"): 17, ("acrobot/balance", "softmax"): 18,
         ("pendulum/swingup", "gradient"): 40, ("acrobot/balance", "gradient"): 37}


def one_run(job) -> tuple:
    task, actor, critic, seed, episodes, out = job
    folder = pathlib.Path(out) / f"{task.replace('/', '-')}-{actor}-{critic}-seed{seed}"
    progress = folder / "progress.csv"
    if progress.exists() and len(run.read_progress(progress)) == episodes:
        rows = run.read_progress(progress)
    else:
        domain, name = task.split("/")
        cfg = config.default_config(domain, name, actor=actor, critic=critic)
        run.prepare_run_folder(folder, overwrite=True)
        rows = run.train(cfg, seed, episodes, folder, media=False)
    half = next((row["episode"] for row in rows if row["success_fraction"] >= 0.5), np.inf)
    return (task, actor, critic, seed, run.episodes_to_success(rows),
            rows[-1]["success_fraction"], max(row["success_fraction"] for row in rows),
            float(np.mean([row["hanging_success"] for row in rows[-5:]])),
            rows[-1]["wall_time"], half)


def _episodes(value: float) -> str:
    """An episode count, or "never" for a run not solved within the budget."""
    return f"{value:.0f}" if np.isfinite(value) else "never"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tasks", default="pendulum/swingup,acrobot/balance")
    parser.add_argument("--actors", default="softmax,gradient")
    parser.add_argument("--critics", default="best,faithful")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/learning"))
    args = parser.parse_args()
    jobs = [(task, actor, critic, seed, args.episodes, str(args.out))
            for task, actor, critic, seed in itertools.product(
                args.tasks.split(","), args.actors.split(","), args.critics.split(","),
                range(args.first_seed, args.first_seed + args.seeds))]
    with multiprocessing.get_context("fork").Pool(args.workers) as pool:
        results = pool.map(one_run, jobs, chunksize=1)
    print(f"{'task':<17} {'actor':<9} {'critic':<9} {'median':>6} {'IQR':>11} "
          f"{'solved':>7} {'final succ':>10} {'best succ':>9} {'to 50%':>6} {'hanging':>7} "
          f"{'paper':>5} {'s/run':>6}")
    for (task, actor, critic), group in itertools.groupby(results, key=lambda r: r[:3]):
        group = list(group)
        episodes = [r[4] for r in group]
        solved = [e for e in episodes if e is not None]
        filled = np.array([e if e is not None else np.inf for e in episodes], float)
        hanging = (f"{np.mean([r[7] for r in group]):.2f}" if task.startswith("pendulum")
                   else "-")  # the acrobot has no hanging start
        median, q1, q3 = (_episodes(v) for v in np.percentile(filled, [50, 25, 75],
                                                                   method="nearest"))
        print(f"{task:<17} {actor:<9} {critic:<9} {median:>6} {q1 + '-' + q3:>11} "
              f"{len(solved):>3}/{len(group):<3} {np.median([r[5] for r in group]):>10.2f} "
              f"{np.median([r[6] for r in group]):>9.2f} "
              f"{_episodes(np.percentile([r[9] for r in group], 50, method='nearest')):>6} "
              f"{hanging:>7} "
              f"{PAPER.get((task, actor), ''):>5} {np.mean([r[8] for r in group]):>6.0f}")


if __name__ == "__main__":
    main()
