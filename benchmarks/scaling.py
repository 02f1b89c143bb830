"""Speed-up of `emrl reproduce` with more workers: the same runs on 1 worker, then on K.

    python benchmarks/scaling.py [--seeds 10] [--episodes 10] [--workers 2] [--repeats 2]
                                 [--backend local]

Each measurement trains the same seeds (pendulum swing-up, the emrl preset) into a fresh temporary folder. The two measurements alternate, `--repeats` times
each, in the order 1, K, K, 1, 1, K, ... so that a machine slowing down or speeding up
steadily during the run (this one is shared) weighs on both alike; the speed-up is the
ratio of the summed wall times, each pair's ratio printed too. The per-run results of
every measurement are checked to be identical.
"""

import argparse
import pathlib
import tempfile
import time

from emrl import reproduce
from suite import progress as progress_file


def timed(jobs, root: pathlib.Path, workers: int, backend: str) -> float:
    start = time.perf_counter()
    reproduce.run_all(jobs, root, backend=backend, workers=workers)
    return time.perf_counter() - start


def results(jobs, root: pathlib.Path) -> list:
    return [[{k: v for k, v in row.items() if k != "wall_time"}
             for row in progress_file.read_progress(root / job.name / "progress.csv")] for job in jobs]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--backend", default="local", choices=reproduce.BACKENDS)
    args = parser.parse_args()
    if args.repeats < 1 or args.workers < 2 or args.seeds < 1 or args.episodes < 1:
        parser.error("--repeats, --seeds and --episodes must be >= 1, --workers >= 2")
    jobs = reproduce.make_jobs([("pendulum", "swingup")], ["emrl"],
                               range(args.seeds), args.episodes)
    seconds = {1: [], args.workers: []}
    per_run = []
    with tempfile.TemporaryDirectory() as temporary:
        for repeat in range(args.repeats):
            order = (1, args.workers) if repeat % 2 == 0 else (args.workers, 1)
            for workers in order:
                root = pathlib.Path(temporary) / f"{repeat}-{workers}"
                seconds[workers].append(timed(jobs, root, workers, args.backend))
                per_run.append(results(jobs, root))
                print(f"  repeat {repeat + 1}: {workers} worker(s) {seconds[workers][-1]:.1f} s",
                      flush=True)
    one, many = sum(seconds[1]), sum(seconds[args.workers])
    pairs = ", ".join(f"{a / b:.2f}x" for a, b in zip(seconds[1], seconds[args.workers]))
    same = all(result == per_run[0] for result in per_run)
    print(f"{len(jobs)} runs of {args.episodes} episodes, {args.backend} backend, "
          f"{args.repeats} repeats: 1 worker {one:.1f} s, {args.workers} workers {many:.1f} s, "
          f"speed-up {one / many:.2f}x (per repeat {pairs}); identical results: {same}")


if __name__ == "__main__":
    main()
