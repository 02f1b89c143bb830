"""The learned return: each task's emrl preset solves most of a few seeds within a budget.

A seed is solved after an episode when its deterministic actor passes the task's success
rule (`suite/evaluation.py`). A quantile over seeds, not one seed's curve, is asserted: a run
that dips for an episode or two (both tasks do, now and then) does not fail the test, while a
learner that stops learning does. Measured with `emrl reproduce --seeds 4 --first-seed 0
--tasks pendulum/swingup --presets emrl --episodes 30 --no-figures` (solved after episodes
7, 9, 6, 9) and the same for acrobot/balance with 12 episodes (4, 9, 3, 4).
"""

import math

import numpy as np

from emrl import run
from emrl.presets import preset
from suite import progress as progress_file

SEEDS = range(4)


def _runs(domain: str, task: str, episodes: int) -> list[list[dict]]:
    return [run.train(preset(domain, task), seed, episodes).rows for seed in SEEDS]


def test_pendulum_emrl_solves_three_of_four_seeds_within_20_episodes():
    runs = _runs("pendulum", "swingup", 20)
    solved = [progress_file.episodes_to_success(rows) for rows in runs]
    assert sum(episode is not None for episode in solved) >= 3, solved
    assert all(rows[0]["success_fraction"] == 0.0 for rows in runs)  # it is learned
    assert sum(rows[-1]["success_fraction"] >= 0.9 and rows[-1]["hanging_success"]
               for rows in runs) >= 3
    assert np.median([rows[-1]["eval_mean_return"] - rows[0]["eval_mean_return"]
                      for rows in runs]) > 300.0


def test_acrobot_emrl_solves_three_of_four_seeds_within_10_episodes():
    runs = _runs("acrobot", "balance", 10)
    solved = [progress_file.episodes_to_success(rows) for rows in runs]
    assert sum(episode is not None for episode in solved) >= 3, solved
    assert all(math.isnan(rows[0]["actor_weight_ess"]) for rows in runs)  # no fit yet
    assert sum(rows[-1]["eval_mean_return"] >= 800.0 for rows in runs) >= 3
