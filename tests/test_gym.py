"""The gymnasium interface: registered ids, gymnasium's own checker, the documented
observation order, seeding and truncation at the task's end."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import suite
import suite.gym  # noqa: F401  (registers the ids)
from suite import rollout


@pytest.mark.parametrize("env_id", sorted(suite.gym.ENV_IDS.values()))
def test_check_env_passes(env_id):
    """gymnasium's check_env accepts the raw environment of each id."""
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("domain, task", sorted(suite.gym.ENV_IDS))
def test_observation_is_the_dm_env_one_flattened(domain, task):
    """The flat observation equals the dm_env observation's values in order (angles,
    then velocities), step by step, and the action space is the motor's limits."""
    env = gym.make(suite.gym.ENV_IDS[(domain, task)])
    reference = suite.load(domain, task)
    observation, _ = env.reset(seed=5)
    physics = env.unwrapped._env.physics
    assert env.action_space.high[0] == physics.torque_limit() == -env.action_space.low[0]
    for _ in range(5):
        expected = rollout.observation_vector(physics.data.qpos[None], physics.data.qvel[None])
        np.testing.assert_allclose(observation, expected[0], atol=1e-12)
        observation, reward, terminated, truncated, _ = env.step(env.action_space.high * 0.5)
        assert not terminated and not truncated
    assert observation.shape == (2 * reference.physics.model.nq,)


def test_reset_seed_repeats_and_differs():
    """reset(seed=s) gives the same start for the same s, another for another s."""
    env = gym.make("emrl/PendulumSwingup-v0", init="uniform")
    first, _ = env.reset(seed=1)
    again, _ = env.reset(seed=1)
    other, _ = env.reset(seed=2)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_truncated_at_the_time_limit():
    """The pendulum's episode ends truncated, not terminated, after its 7 s (700 steps)."""
    env = gym.make("emrl/PendulumSwingup-v0")
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.zeros(1))
        steps += 1
    assert (steps, terminated, truncated) == (700, False, True)


def test_task_keywords_reach_the_task():
    """make's keyword arguments are the task's: init='bottom' starts hanging still."""
    env = gym.make("emrl/PendulumSwingup-v0", init="bottom")
    observation, _ = env.reset(seed=0)
    np.testing.assert_allclose(np.abs(observation), [np.pi, 0.0])
