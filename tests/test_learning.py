"""The learned return: each task's emrl preset solves most of a few seeds within a budget.

A seed is solved after an episode when its deterministic actor passes the task's success
rule (`suite/evaluation.py`). A quantile over seeds, not one seed's curve, is asserted: a run
that dips for an episode or two (both tasks do, now and then) does not fail the test, while a
learner that stops learning does. Measured with `emrl reproduce --seeds 4 --first-seed 0
--tasks pendulum/swingup --presets emrl --episodes 30 --no-figures` (solved after episodes
5, 9, 7, 9) and the same for acrobot/balance with 12 episodes (4, 9, 3, 4). The last test
checks benchmarks/learned_return_calibration.py, which counts how often a learner passes a
test of this kind over the seed draws of its runs (record 47).
"""

import math
from itertools import combinations

import numpy as np
import pytest
from learned_return_calibration import pass_probability  # benchmarks/

import suite
from emrl import reproduce
from emrl.agent import Agent
from emrl.presets import preset
from suite import evaluation
from suite import progress as progress_file

SEEDS = range(4)


def _runs(domain: str, task: str, episodes: int, root) -> list[list[dict]]:
    """Each seed's progress rows of the emrl preset, trained as `emrl reproduce` trains them,
    on two worker processes (a run's bits do not depend on the process it runs in)."""
    jobs = reproduce.make_jobs([(domain, task)], ["emrl"], SEEDS, episodes)
    reproduce.run_all(jobs, root, workers=2)
    return [progress_file.read_progress(root / job.name / "progress.csv") for job in jobs]


def test_pendulum_emrl_solves_three_of_four_seeds_within_20_episodes(tmp_path):
    runs = _runs("pendulum", "swingup", 20, tmp_path)
    solved = [progress_file.episodes_to_success(rows) for rows in runs]
    assert sum(episode is not None for episode in solved) >= 3, solved
    # it is learned: the untrained agent succeeds from no start, one episode solves no seed
    config = preset("pendulum", "swingup")
    env = suite.load("pendulum", "swingup")
    untrained = Agent(config, env.physics.torque_limit())
    before = evaluation.evaluate(env, "pendulum", untrained.deterministic_policy)
    assert before.success_fraction == 0
    assert not any(rows[0]["solved"] for rows in runs)
    assert sum(rows[-1]["success_fraction"] >= 0.9 and rows[-1]["hanging_success"]
               for rows in runs) >= 3
    assert np.median([rows[-1]["eval_mean_return"] - rows[0]["eval_mean_return"]
                      for rows in runs]) > 300.0


def test_acrobot_emrl_solves_three_of_four_seeds_within_10_episodes(tmp_path):
    runs = _runs("acrobot", "balance", 10, tmp_path)
    solved = [progress_file.episodes_to_success(rows) for rows in runs]
    assert sum(episode is not None for episode in solved) >= 3, solved
    assert all(math.isnan(rows[0]["actor_weight_ess"]) for rows in runs)  # no fit yet
    assert sum(rows[-1]["eval_mean_return"] >= 800.0 for rows in runs) >= 3


def test_the_calibration_counts_passing_subsets_as_enumerating_them_does():
    rng = np.random.default_rng(0)
    solved, steady = list(rng.random(9) < 0.7), list(rng.random(9) < 0.6)
    for n, k in ((4, 3), (6, 5)):
        draws = list(combinations(range(9), n))
        passing = sum(sum(solved[i] for i in draw) >= k and sum(steady[i] for i in draw) >= k
                      for draw in draws)
        assert pass_probability(solved, steady, n, k) == pytest.approx(passing / len(draws))
