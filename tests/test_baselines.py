"""The SAC baseline's side of the comparison that runs without Stable-Baselines3: its runs'
names, the training starts it takes from the emrl preset, and its summary table."""

import math

import sac


def _rows(solved_at, episodes=12, swingup=2.5, wall=1.0):
    return [{"episode": e, "solved": int(solved_at is not None and e >= solved_at),
             "success_fraction": 1.0 if solved_at is not None and e >= solved_at else 0.0,
             "swingup_time": swingup, "eval_mean_return": 10.0 * e, "wall_time": wall * e}
            for e in range(1, episodes + 1)]


def test_summary_row_counts_unsolved_seeds_as_never():
    """Median over seeds with an unsolved one as never; range over the solved; the last 10
    episodes' mean success; the final swing-up's median; wall time per episode."""
    row = sac.summary_row("SAC", [_rows(3), _rows(5), _rows(None)])
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    assert cells[:3] == ["SAC", "5 (3-5)", "2 / 3 within 12"]
    assert cells[3] == "0.60"  # last 10 of 12 episodes: 10, 8 and 0 solved, of 30
    assert cells[4:] == ["2.50", "1.00"]
    assert sac.summary_row("x", [_rows(None), _rows(None)]).split("|")[2].strip() == "never (-)"


def test_acrobot_rows_have_no_swing_up_time():
    """The acrobot's swing-up column is '-', not nan."""
    row = sac.summary_row("SAC", [_rows(2, swingup=math.nan)])
    assert row.split("|")[5].strip() == "-"


def test_run_names_and_training_starts_follow_the_preset():
    """A run folder is DOMAIN-TASK-sac-seedS, the name `emrl reproduce` gives its own runs."""
    assert sac.Args("pendulum", "swingup", 61).name == "pendulum-swingup-sac-seed61"
    assert sac.SAC_COLUMNS[:2] == ("episode", "train_return")
    assert sac.SAC_COLUMNS[-1] == "wall_time"


def test_restarts_end_an_episode_at_a_fall():
    """The acrobot's wrapper terminates at the fall rule's angle and not before."""
    import numpy as np

    import suite
    import suite.gym

    env = sac.Restarts(suite.gym.make("acrobot", "balance"), suite.fall_rule("acrobot"), 0.5)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        observation, _, terminated, truncated, _ = env.step(np.zeros(1))
        steps += 1
    assert terminated and not truncated and np.abs(observation[:2]).max() > 0.5
    assert steps < 1000  # falls before the 10 s limit
