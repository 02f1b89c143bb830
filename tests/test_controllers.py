"""The reference controllers solve their tasks: each task is shown solvable."""

import numpy as np

import suite
from suite import controllers, rollout


def time_to_upright(trajectory):
    """Settling time into |q| <= 10 deg, |qdot| <= 0.5 rad/s."""
    return rollout.settle_time(trajectory, np.deg2rad(10), 0.5)


def test_pendulum_reference_swings_up_from_hanging_and_stays():
    env = suite.load("pendulum", "swingup", task_kwargs={"init": "bottom"})
    trajectory = rollout.rollout(env, controllers.reference_policy(env))
    assert np.all(np.abs(trajectory.actions) <= 5.0)
    arrival = time_to_upright(trajectory)
    # The minimum-time optimum for this plant is about 2.2 s; energy pumping takes 2.63 s.
    assert 2.0 < arrival < 3.0
    assert trajectory.episode_return > 450


def test_pendulum_reference_from_uniform_states():
    env = suite.load("pendulum", "swingup", task_kwargs={"init": "uniform",
                                                         "random": np.random.RandomState(0)})
    policy = controllers.reference_policy(env)
    arrivals = [time_to_upright(rollout.rollout(env, policy)) for _ in range(10)]
    assert max(arrivals) < 5.0


def test_acrobot_lqr_balances_the_initial_distribution():
    env = suite.load("acrobot", "balance", task_kwargs={"random": np.random.RandomState(0)})
    policy = controllers.reference_policy(env)
    balanced = 0
    for _ in range(50):
        trajectory = rollout.rollout(env, policy)
        angles = suite.common.wrap_angle(trajectory.qpos[-200:])
        balanced += bool(np.all(np.abs(angles) <= 0.2))
    assert balanced / 50 >= 0.98


def test_settle_time_of_a_hand_made_trajectory():
    times = np.arange(5) * 0.01
    qpos = np.array([[3.0], [0.5], [0.05], [0.0], [0.0]])
    trajectory = rollout.Trajectory(times, qpos, np.zeros((5, 1)), np.zeros((4, 1)), np.zeros(4))
    assert rollout.settle_time(trajectory, 0.1, 1.0) == 0.02
    assert rollout.settle_time(trajectory, 1.0, 1.0) == 0.01
    qpos[-1] = 1.0
    assert rollout.settle_time(trajectory, 0.1, 1.0) == np.inf


def test_zero_policy_does_not_balance():
    env = suite.load("acrobot", "balance", task_kwargs={"random": np.random.RandomState(0)})
    trajectory = rollout.rollout(env, controllers.zero_policy(env))
    assert np.max(np.abs(suite.common.wrap_angle(trajectory.qpos[-1]))) > 0.2


def test_dlqr_stabilises_a_double_integrator():
    a = np.array([[1.0, 0.1], [0.0, 1.0]])
    b = np.array([[0.005], [0.1]])
    gain = controllers.dlqr(a, b, np.eye(2), np.array([[1.0]]))
    assert np.max(np.abs(np.linalg.eigvals(a - b @ gain))) < 1.0
