"""Running a policy through an environment and keeping the trajectory."""

import dataclasses
from typing import Callable

import mujoco
from mujoco import rollout as mujoco_rollout
import numpy as np
from dm_control.rl import control

from suite.common import wrap_angle

Policy = Callable[[dict], np.ndarray]


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """States, actions and rewards of one episode; states include the initial one."""

    times: np.ndarray  # (T + 1,) seconds
    qpos: np.ndarray  # (T + 1, nq)
    qvel: np.ndarray  # (T + 1, nv)
    actions: np.ndarray  # (T, nu), as applied after MuJoCo's clipping
    rewards: np.ndarray  # (T,)

    @property
    def episode_return(self) -> float:
        """Undiscounted sum of rewards."""
        return float(self.rewards.sum())


def rollout(env: control.Environment, policy: Policy, start=None) -> Trajectory:
    """Runs `policy` for one episode of `env` from its reset state, or from `start`, a
    (qpos, qvel) pair put in place after the reset."""
    physics = env.physics
    time_step = env.reset()
    if start is not None:
        with physics.reset_context():
            physics.data.qpos[:], physics.data.qvel[:] = start
        time_step = time_step._replace(observation=env.task.get_observation(physics))
    qpos, qvel, actions, rewards, times = [], [], [], [], []

    def record():
        qpos.append(physics.data.qpos.copy())
        qvel.append(physics.data.qvel.copy())
        times.append(physics.data.time)

    record()
    while not time_step.last():
        time_step = env.step(policy(time_step.observation))
        actions.append(physics.data.ctrl.copy())
        rewards.append(time_step.reward)
        record()
    return Trajectory(np.array(times), np.array(qpos), np.array(qvel),
                      np.array(actions), np.array(rewards))


def settle_time(trajectory: Trajectory, angle: float, velocity: float) -> float:
    """First time after which every |q| <= angle and |qdot| <= velocity hold to the end.

    Angles are wrapped to [-pi, pi) first; returns inf if the last state is outside.
    """
    outside = ((np.abs(wrap_angle(trajectory.qpos)) > angle).any(axis=1)
               | (np.abs(trajectory.qvel) > velocity).any(axis=1))
    if outside[-1]:
        return np.inf
    if not outside.any():
        return 0.0
    return float(trajectory.times[np.flatnonzero(outside)[-1] + 1] - trajectory.times[0])


def episode_steps(env: control.Environment) -> int:
    """Control steps in one episode of `env` (its time limit over its control step)."""
    return int(round(env._step_limit))  # dm_control keeps it private; it is fixed at load


def observation_vector(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """The flat observation of the suite's hinge-joint tasks: wrapped angles, then velocities."""
    return np.concatenate([wrap_angle(qpos), qvel], axis=-1)


_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS  # the state mujoco.rollout steps from


def batch_rollout(env: control.Environment, policy: Callable[[np.ndarray], np.ndarray],
                  qpos0: np.ndarray, qvel0: np.ndarray, n_steps: int) -> dict[str, np.ndarray]:
    """Runs a batch policy from B initial states on `env`'s model, raw MuJoCo.

    `policy` maps observation vectors (B, nq + nv) (see `observation_vector`) to actions
    (B, nu); each action is clipped to the actuator range and held for one control step, all
    B starts stepped by one call of `mujoco.rollout` a control step, so that no Python work
    a step grows with B. Returns "qpos" (B, n_steps + 1, nq), "qvel", "actions" (B, n_steps,
    nu) and "rewards" (B, n_steps), the task's reward of each state after its step.
    """
    physics = env.physics
    model = physics.model.ptr
    n_sub = int(round(env.control_timestep() / physics.timestep()))
    low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    batch, nq, nv = qpos0.shape[0], model.nq, model.nv
    qpos = np.empty((batch, n_steps + 1, nq))
    qvel = np.empty((batch, n_steps + 1, nv))
    actions = np.empty((batch, n_steps, model.nu))
    qpos[:, 0], qvel[:, 0] = qpos0, qvel0
    state = np.zeros((batch, mujoco.mj_stateSize(model, _FULL)))
    first = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)  # qpos, then qvel
    state[:, first:first + nq], state[:, first + nq:first + nq + nv] = qpos0, qvel0
    held = np.empty((batch, n_sub, model.nu))
    after = np.empty((batch, n_sub, state.shape[1]))
    roller, data = _roller(physics, model)
    models = [model] * batch
    for step in range(n_steps):
        action = np.clip(policy(observation_vector(qpos[:, step], qvel[:, step])), low, high)
        actions[:, step] = action
        held[:] = action[:, None, :]
        roller.rollout(models, [data], state, held, nstep=n_sub, skip_checks=True, state=after)
        state[:] = after[:, -1]
        qpos[:, step + 1] = state[:, first:first + nq]
        qvel[:, step + 1] = state[:, first + nq:first + nq + nv]
    rewards = env.task.reward_of_states(wrap_angle(qpos[:, 1:]), qvel[:, 1:])
    return {"qpos": qpos, "qvel": qvel, "actions": actions, "rewards": rewards}


def _roller(physics, model) -> tuple:
    """A single-thread `mujoco.rollout.Rollout` and an MjData of `model`, made once per
    physics and kept on it: made afresh each call, thousands a call (the critic benchmark's
    Monte Carlo), MjData grew the heap by ~0.4 MB a rollout until 24 GB ran out."""
    owner, roller, data = getattr(physics, "_batch_rollout", (None, None, None))
    if owner is not model:
        roller, data = mujoco_rollout.Rollout(nthread=0), mujoco.MjData(model)
        physics._batch_rollout = (model, roller, data)
    return roller, data
