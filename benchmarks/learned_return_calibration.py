"""How often a healthy learner passes a learned-return test of k-of-n seeds (record 47).

    python benchmarks/learned_return_calibration.py RUNS

RUNS is a folder of run folders (`emrl reproduce`'s OUT/runs) of one preset on one task. A test
passes for n runs when at least k = ceil(0.75 n) are solved within E episodes and at least k
are steady: a return of 800 or more after episode E alone, or as the median over episodes E-2
to E. Printed, for n in 4, 6, 8 and E in 10, 12, 15: the share of n-run subsets that pass.
"""

import itertools
import math
import pathlib
import sys

import numpy as np

from suite import progress as progress_file


def pass_probability(solved: list[bool], steady: list[bool], n: int, k: int) -> float:
    """The share of n-subsets with >= k solved and >= k steady (hypergeometric counts)."""
    kinds = [sum((a, b) == kind for a, b in zip(solved, steady))
             for kind in ((0, 0), (0, 1), (1, 0), (1, 1))]
    total = passed = 0
    for draw in itertools.product(*(range(min(size, n) + 1) for size in kinds)):
        if sum(draw) == n:
            ways = math.prod(math.comb(size, taken) for size, taken in zip(kinds, draw))
            total += ways
            passed += ways * (draw[2] + draw[3] >= k and draw[1] + draw[3] >= k)
    return passed / total


def main(folder: pathlib.Path) -> None:
    runs = [progress_file.read_progress(run / "progress.csv")
            for run in sorted(folder.iterdir()) if (run / "progress.csv").exists()]
    first = [progress_file.episodes_to_success(rows) for rows in runs]
    print(f"{len(runs)} runs; pass probability with the return of episode E / the median")
    for n, budget in itertools.product((4, 6, 8), (10, 12, 15)):
        solved = [e is not None and e <= budget for e in first]
        returns = np.array([[r["eval_mean_return"] for r in rows[budget - 3:budget]] for rows in runs])
        alone, median = returns[:, -1] >= 800.0, np.median(returns, axis=1) >= 800.0
        k = math.ceil(0.75 * n)
        print(f"n={n} k={k} E={budget}: {pass_probability(solved, alone, n, k):.3f} / "
              f"{pass_probability(solved, median, n, k):.3f} (solved {np.mean(solved):.3f})")


if __name__ == "__main__":
    if len(sys.argv) != 2 or not pathlib.Path(sys.argv[1]).is_dir():
        sys.exit("usage: python benchmarks/learned_return_calibration.py RUNS (a folder of runs)")
    main(pathlib.Path(sys.argv[1]))
