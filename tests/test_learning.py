"""Regression on the learned return: a fixed seed, a fixed number of episodes.

Measured with `emrl train pendulum swingup --episodes 20 --seed 0` on the development machine:
after episode 20 the deterministic actor succeeds from 30% of the 30 evaluation starts (0%
after episodes 1-16) and its mean evaluation return is 373 (258 after episode 1). The
thresholds leave room for last-bit differences of BLAS on other machines. The hanging start
is not asserted: the learner does not reach it (see the README's results).
"""

from emrl import run
from emrl.config import default_config


def test_pendulum_learns_to_catch_from_the_upper_states():
    rows = run.train(default_config("pendulum", "swingup"), seed=0, episodes=20)
    first, last = rows[0], rows[-1]
    assert first["success_fraction"] == 0.0
    assert last["success_fraction"] >= 0.2
    assert last["eval_mean_return"] >= first["eval_mean_return"] + 80
    assert last["critic_mc_correlation"] > 0.5
