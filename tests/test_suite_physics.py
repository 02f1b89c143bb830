"""The suite's physics against the equations of motion, and the tasks' contracts."""

import mujoco
import numpy as np
import pytest
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control

import suite
from suite import rollout

# Doya (2000) pendulum and Spong (1995) acrobot, as documented in models/*.xml.
PENDULUM = dict(m=1.0, l=1.0, g=9.8, mu=0.01, umax=5.0)
ACROBOT = dict(m1=1.0, m2=1.0, l1=1.0, lc1=0.5, lc2=1.0, i1=0.083, i2=0.33, g=9.8, mu=0.01,
               umax=20.0)


def pendulum_qddot(q, qdot, u, m, l, g, mu, umax):  # noqa: E741 (the paper's l)
    """m l^2 qddot = -mu qdot + m g l sin q + u, q from the upright."""
    return (-mu * qdot + m * g * l * np.sin(q) + np.clip(u, -umax, umax)) / (m * l**2)


def acrobot_qddot(q, qdot, u, m1, m2, l1, lc1, lc2, i1, i2, g, mu, umax):
    """Two-link manipulator equations M qddot + C qdot + G + mu qdot = (0, u), q from upright."""
    c2 = np.cos(q[1])
    h = m2 * l1 * lc2 * np.sin(q[1])
    mass = np.array([
        [i1 + i2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2),
         i2 + m2 * (lc2**2 + l1 * lc2 * c2)],
        [i2 + m2 * (lc2**2 + l1 * lc2 * c2), i2 + m2 * lc2**2]])
    coriolis = np.array([-h * (2 * qdot[0] * qdot[1] + qdot[1]**2), h * qdot[0]**2])
    gravity = np.array([
        -(m1 * lc1 + m2 * l1) * g * np.sin(q[0]) - m2 * lc2 * g * np.sin(q[0] + q[1]),
        -m2 * lc2 * g * np.sin(q[0] + q[1])])
    torque = np.array([0.0, np.clip(u, -umax, umax)])
    return np.linalg.solve(mass, torque - coriolis - gravity - mu * qdot)


def test_pendulum_acceleration_matches_equation_of_motion():
    env = suite.load("pendulum", "swingup")
    physics = env.physics
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, qdot, u = rng.uniform(-np.pi, np.pi), rng.uniform(-8, 8), rng.uniform(-8, 8)
        physics.data.qpos[:], physics.data.qvel[:], physics.data.ctrl[:] = q, qdot, u
        physics.forward()
        expected = pendulum_qddot(q, qdot, u, **PENDULUM)
        np.testing.assert_allclose(physics.data.qacc[0], expected, rtol=1e-5, atol=1e-6)


def test_acrobot_acceleration_matches_manipulator_equations():
    env = suite.load("acrobot", "balance")
    physics = env.physics
    rng = np.random.default_rng(1)
    for _ in range(200):
        q, qdot, u = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-6, 6, 2), rng.uniform(-30, 30)
        physics.data.qpos[:], physics.data.qvel[:], physics.data.ctrl[:] = q, qdot, u
        physics.forward()
        expected = acrobot_qddot(q, qdot, u, **ACROBOT)
        np.testing.assert_allclose(physics.data.qacc, expected, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("domain,task,limit", [("pendulum", "swingup", 5.0),
                                               ("acrobot", "balance", 20.0)])
def test_torque_above_limit_is_clipped(domain, task, limit):
    env = suite.load(domain, task)
    spec = env.action_spec()
    assert spec.minimum[0] == -limit and spec.maximum[0] == limit
    env.reset()
    physics = env.physics
    state = physics.get_state().copy()
    accelerations = []
    for u in (limit, 3 * limit):
        physics.set_state(state)
        physics.data.ctrl[:] = u
        physics.forward()
        accelerations.append(physics.data.qacc.copy())
    np.testing.assert_allclose(accelerations[0], accelerations[1])


def test_rk4_step_is_accurate_against_a_fine_integration():
    env = suite.load("pendulum", "swingup", task_kwargs={"init": "uniform",
                                                         "random": np.random.RandomState(3)})
    env.reset()
    q, qdot = env.physics.data.qpos[0], env.physics.data.qvel[0]
    for _ in range(100):  # one second at torque 2
        env.step([2.0])
    h = 1e-4
    for _ in range(10_000):  # semi-implicit Euler with a step 100 times finer
        qdot += h * pendulum_qddot(q, qdot, 2.0, **PENDULUM)
        q += h * qdot
    assert abs(env.physics.data.qpos[0] - q) < 1e-3
    assert abs(env.physics.data.qvel[0] - qdot) < 1e-3


def test_pendulum_episode_is_700_steps_of_10_ms_with_reward_23():
    env = suite.load("pendulum", "swingup", task_kwargs={"random": np.random.RandomState(0),
                                                         "nu1": 0.5, "nu2": 4.0})
    assert env.control_timestep() == pytest.approx(0.01)
    time_step = env.reset()
    steps = 0
    while not time_step.last():
        time_step = env.step([1.0])
        steps += 1
        q, qdot = time_step.observation["angle"][0], time_step.observation["velocity"][0]
        assert -np.pi <= q < np.pi
        assert time_step.reward == pytest.approx(np.exp(-q**2 / 0.5 - qdot**2 / 4.0))
        assert time_step.reward == env.task.reward_of_states(  # the array form, to the bit
            time_step.observation["angle"], time_step.observation["velocity"])
        assert q == suite.common.wrap_angle(env.physics.data.qpos[0])
    assert steps == 700
    assert env.physics.data.time == pytest.approx(7.0)


def test_pendulum_initial_state_distributions():
    def initial(init, seed):
        env = suite.load("pendulum", "swingup",
                         task_kwargs={"init": init, "random": np.random.RandomState(seed)})
        obs = env.reset().observation
        return obs["angle"][0], obs["velocity"][0]

    upright = np.array([initial("upright", s) for s in range(30)])
    assert np.all(np.abs(upright[:, 0]) <= 0.3) and np.all(upright[:, 1] == 0.0)
    assert np.std(upright[:, 0]) > 0.05
    assert initial("bottom", 0) == (-np.pi, 0.0)
    uniform = np.array([initial("uniform", s) for s in range(30)])
    assert np.max(np.abs(uniform[:, 0])) > 2.0 and np.max(np.abs(uniform[:, 1])) > 1.0
    assert np.all(np.abs(uniform[:, 1]) <= 2.0)
    assert initial("upright", 7) == initial("upright", 7)


def test_acrobot_observation_reward_and_initial_state():
    env = suite.load("acrobot", "balance", task_kwargs={"random": np.random.RandomState(0)})
    time_step = env.reset()
    angles = time_step.observation["angles"]
    assert angles.shape == (2,) and np.all(np.abs(angles) <= 0.05)
    assert np.all(time_step.observation["velocities"] == 0.0)
    steps = 0
    while not time_step.last():
        time_step = env.step([0.0])
        steps += 1
        assert 0.0 <= time_step.reward <= 1.0
    assert steps == 1000
    assert time_step.reward < 0.1  # it falls without control


@pytest.mark.parametrize("action,message", [([np.nan], "finite"), ([np.inf], "finite"),
                                            ([1.0, 2.0], "shape"), ([[1.0]], "shape")])
def test_bad_action_raises_before_reaching_physics(action, message):
    env = suite.load("pendulum", "swingup")
    env.reset()
    before = env.physics.data.time
    with pytest.raises(ValueError, match=message):
        env.step(action)
    assert env.physics.data.time == before


@pytest.mark.parametrize("domain,task", suite.ALL_TASKS)
def test_the_suites_step_makes_dm_controls_mujoco_calls(domain, task):
    """common.Physics.step, the cheaper step, leaves the physics as dm_control's step does."""
    ours, theirs = (suite.load(domain, task).physics for _ in range(2))
    rng = np.random.default_rng(0)
    for physics in (ours, theirs):
        physics.data.qpos[:] = [0.5, -0.3][:physics.model.nq]
        physics.forward()
    for torque in rng.uniform(-30.0, 30.0, 50):
        ours.set_control([torque])
        theirs.set_control([torque])
        ours.step(2)
        dm_mujoco.Physics.step(theirs, 2)
    for field in ("qpos", "qvel", "xpos", "xquat", "qacc", "time"):
        assert np.array_equal(getattr(ours.data, field), getattr(theirs.data, field)), field


def test_an_unstable_state_raises_physics_error_as_in_dm_control():
    physics = suite.load("pendulum", "swingup").physics
    physics.data.qvel[0] = np.nan
    with pytest.raises(control.PhysicsError, match="mjWARN_BADQVEL"):
        physics.step()
    physics.data.qvel[0] = np.inf
    with physics.suppress_physics_errors():  # logged, not raised
        physics.step()
    assert np.isfinite(physics.data.qvel).all()  # MuJoCo reset the state


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(ValueError, match="pendulum, acrobot"):
        suite.load("cartpole", "swingup")
    with pytest.raises(ValueError, match="valid tasks: swingup"):
        suite.load("pendulum", "balance")
    with pytest.raises(ValueError, match="init must be one of"):
        suite.load("pendulum", "swingup", task_kwargs={"init": "sideways"})
    assert ("pendulum", "swingup") in suite.ALL_TASKS and ("acrobot", "balance") in suite.ALL_TASKS


def test_batch_rollouts_are_mj_steps_and_reuse_their_mujoco_data():
    """A batch rollout equals stepping each start by hand with mj_step, to the bit; a second
    call reuses the same MjData (none made per call) and gives the same trajectories."""
    env = suite.load("acrobot", "balance")
    qpos0 = np.random.default_rng(0).uniform(-0.3, 0.3, (6, 2))
    qvel0 = np.zeros((6, 2))

    def policy(observations):
        return -10.0 * observations[:, 1:2]

    first = rollout.batch_rollout(env, policy, qpos0, qvel0, 50)
    model = env.physics.model.ptr
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos0[3], qvel0[3]
    for step in range(50):
        data.ctrl[:] = np.clip(policy(rollout.observation_vector(data.qpos, data.qvel)[None]),
                               -20.0, 20.0)[0]
        for _ in range(2):  # two physics steps a control step
            mujoco.mj_step(model, data)
        np.testing.assert_array_equal(first["qpos"][3, step + 1], data.qpos)
        np.testing.assert_array_equal(first["qvel"][3, step + 1], data.qvel)
    kept = env.physics._batch_rollout
    again = rollout.batch_rollout(env, policy, qpos0[:4], qvel0[:4], 50)
    assert env.physics._batch_rollout[2] is kept[2]
    for key in ("qpos", "qvel", "actions", "rewards"):
        np.testing.assert_array_equal(again[key], first[key][:4])
