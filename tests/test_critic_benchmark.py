"""A test-sized run of the critic-accuracy benchmark (benchmarks/critic_accuracy.py)."""

import numpy as np
import pytest

import suite
import critic_benchmark as cb
from emrl import run
from suite import controllers


def test_holding_the_action_makes_its_effect_visible_to_monte_carlo():
    held = cb.make_test_set(cb.variant_config(cb.VARIANTS["hold 10"]), 8, 12, seed=7)
    single = cb.make_test_set(cb.variant_config(cb.VARIANTS["faithful (13)"]), 8, 12, seed=7)
    # Holding +-umax/2 for 0.1 s instead of 0.01 s moves Q_MC by several times more.
    assert np.mean(np.abs(held.slope_difference)) > 3 * np.mean(np.abs(single.slope_difference))
    assert np.all(held.pair_q > 0) and np.all(held.pair_q < 1 / (1 - 0.99))


@pytest.mark.parametrize("name", [name for name in cb.VARIANTS if "replay" not in name])
def test_every_q_variant_learns_from_its_episodes(name):
    """A variant without replay learns on-line: after one behaviour episode its Q is not the
    untrained constant (the variants once inherited online_critic=false and learned nothing)."""
    config = cb.variant_config(cb.VARIANTS[name])
    tests = cb.make_test_set(config, 6, 4, seed=14)
    scores = cb.evaluate_variant(config, episodes=1, seed=4, tests=tests)
    assert scores[0]["rmse"] < np.sqrt(np.mean(tests.pair_q ** 2))  # Q = 0 would be this


def test_default_critic_is_scored_against_monte_carlo():
    config = cb.variant_config(cb.VARIANTS["V+model (default)"])
    tests = cb.make_test_set(config, 10, 10, seed=8)
    scores = cb.evaluate_variant(config, episodes=2, seed=1, tests=tests)
    assert len(scores) == 2
    for score in scores:
        assert -1.0 <= score["correlation"] <= 1.0
        assert 0.0 <= score["slope_sign"] <= 1.0
        assert np.isfinite(score["rmse"]) and score["slope_ratio"] >= 0.0
    # After two episodes of data the critic's level is within a third of Monte Carlo's.
    assert scores[-1]["rmse"] < np.mean(tests.pair_q) / 3


def test_slope_decomposition_with_both_parts_true_is_monte_carlo_q():
    config = cb.variant_config(cb.VARIANTS["V+model (default)"])
    tests = cb.make_test_set(config, 4, 16, seed=9)
    scores = cb.evaluate_variant(config, episodes=2, seed=2, tests=tests, decompose=(2,))
    assert "sign_true_model" not in scores[0]
    last = scores[-1]
    assert all(0.0 <= last[key] <= 1.0 for key in ("sign_true_model", "sign_mc_value"))
    # The true outcome and Monte-Carlo V give Monte-Carlo Q's slope, up to its noise.
    assert last["sign_true_both"] >= 0.8
    resolved = np.abs(tests.slope_difference) > 2 * tests.slope_stderr
    assert resolved.sum() >= 4


def test_a_pooled_test_set_scores_as_its_parts_weighted_by_their_sizes():
    config = cb.variant_config(cb.VARIANTS["V+model (default)"])
    parts = [cb.make_test_set(config, 4, 6, seed=11), cb.make_test_set(config, 4, 10, seed=12)]
    tests = cb.pooled(parts)
    assert tests.slope_states.shape == (16, 2) and tests.pair_q.shape == (8,)
    # The critic's training does not depend on the test set: one seed, one critic, three scores.
    whole, *each = [cb.evaluate_variant(config, episodes=1, seed=3, tests=t)[0]
                    for t in (tests, *parts)]
    assert np.isclose(whole["slope_sign"], (6 * each[0]["slope_sign"]
                                            + 10 * each[1]["slope_sign"]) / 16)
    assert np.isclose(whole["rmse"] ** 2, (each[0]["rmse"] ** 2 + each[1]["rmse"] ** 2) / 2)


def test_same_episodes_gives_every_variant_the_same_behaviour_episodes(monkeypatch):
    tests = cb.make_test_set(cb.variant_config({}), 2, 2, seed=13)
    seen = []

    def recording(env, learner, rng):
        episode = run.run_episode(env, learner, rng)
        seen.append(np.array(episode.actions))
        return episode

    monkeypatch.setattr(cb, "run_episode", recording)
    actions = {}
    for same in (False, True):
        for value_replay in ("0", "3"):  # replays that draw differently from the generator
            seen.clear()
            cb.evaluate_variant(cb.variant_config({"value_replay": value_replay}), episodes=2,
                                seed=4, tests=tests, same_episodes=same)
            actions[same, value_replay] = np.concatenate(seen)
    np.testing.assert_array_equal(actions[True, "0"], actions[True, "3"])
    assert not np.array_equal(actions[False, "0"], actions[False, "3"])


def test_monte_carlo_returns_in_chunks_equal_them_at_once(monkeypatch):
    env = suite.load("pendulum", "swingup")
    reference = controllers.reference_policy(env)
    states = np.random.default_rng(5).uniform(-1.0, 1.0, (5, 2))
    actions = np.linspace(-4.0, 4.0, 5)
    at_once = cb.monte_carlo_returns(env, reference, states, actions, 10, 0.99, seed=6)
    monkeypatch.setattr(cb, "MAX_ROLLOUTS", 2 * cb.MC_ROLLOUTS)  # 2 states a batch
    chunked = cb.monte_carlo_returns(env, reference, states, actions, 10, 0.99, seed=6)
    assert at_once.shape == (5, cb.MC_ROLLOUTS)
    np.testing.assert_array_equal(chunked, at_once)
