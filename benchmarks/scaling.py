"""Speed-up of `emrl reproduce` with more workers: the same runs on 1 worker, then on K.

    python benchmarks/scaling.py [--seeds 10] [--episodes 10] [--workers 2] [--backend local]

Each measurement trains the same seeds (pendulum swing-up, soft-max actor, the default
critic) into a fresh temporary folder; the speed-up is the ratio of the two wall times,
measured in one run. The per-run results are checked to be identical between the two.
"""

import argparse
import pathlib
import tempfile
import time

from emrl import reproduce, run


def timed(jobs, root: pathlib.Path, workers: int, backend: str) -> float:
    start = time.perf_counter()
    reproduce.run_all(jobs, root, backend=backend, workers=workers)
    return time.perf_counter() - start


def results(jobs, root: pathlib.Path) -> list:
    return [[{k: v for k, v in row.items() if k != "wall_time"}
             for row in run.read_progress(root / job.name / "progress.csv")] for job in jobs]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--backend", default="local", choices=reproduce.BACKENDS)
    args = parser.parse_args()
    jobs = reproduce.make_jobs([("pendulum", "swingup")], ["softmax"], ["best"],
                               range(args.seeds), args.episodes)
    with tempfile.TemporaryDirectory() as temporary:
        one = timed(jobs, pathlib.Path(temporary) / "one", 1, args.backend)
        many = timed(jobs, pathlib.Path(temporary) / "many", args.workers, args.backend)
        same = results(jobs, pathlib.Path(temporary) / "one") == results(
            jobs, pathlib.Path(temporary) / "many")
    print(f"{len(jobs)} runs of {args.episodes} episodes, {args.backend} backend: "
          f"1 worker {one:.1f} s, {args.workers} workers {many:.1f} s, speed-up "
          f"{one / many:.2f}x; identical results: {same}")


if __name__ == "__main__":
    main()
