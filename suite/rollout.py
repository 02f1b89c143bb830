"""Running a policy through an environment and keeping the trajectory."""

import dataclasses
from typing import Callable

import mujoco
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


def batch_rollout(env: control.Environment, policy: Callable[[np.ndarray], np.ndarray],
                  qpos0: np.ndarray, qvel0: np.ndarray, n_steps: int) -> dict[str, np.ndarray]:
    """Runs a batch policy from B initial states on copies of `env`'s model, raw MuJoCo.

    `policy` maps observation vectors (B, nq + nv) (see `observation_vector`) to actions
    (B, nu); each action is clipped to the actuator range and held for one control step.
    Returns "qpos" (B, n_steps + 1, nq), "qvel", "actions" (B, n_steps, nu) and "rewards"
    (B, n_steps), the task's reward of each state after its step.
    """
    model = env.physics.model.ptr
    spare = _spare_data(env.physics, model)
    datas = [spare.pop() for _ in range(min(qpos0.shape[0], len(spare)))]
    for data in datas:
        mujoco.mj_resetData(model, data)  # as a fresh MjData: mj_makeData resets it too
    datas += [mujoco.MjData(model) for _ in range(qpos0.shape[0] - len(datas))]
    try:
        return _run_batch(env, policy, model, datas, qpos0, qvel0, n_steps)
    finally:
        spare.extend(datas)


def _spare_data(physics, model) -> list:
    """The MjData of `model` that batch rollouts on `physics` made and gave back.

    Made afresh each call, thousands a call (the critic benchmark's Monte Carlo) grew the
    heap by ~0.4 MB a rollout, never returned, until 24 GB ran out; reused, they stay.
    """
    owner, spare = getattr(physics, "_spare_rollout_data", (None, []))
    if owner is not model:
        spare = []
        physics._spare_rollout_data = (model, spare)
    return spare


def _run_batch(env, policy, model, datas: list, qpos0: np.ndarray, qvel0: np.ndarray,
               n_steps: int) -> dict[str, np.ndarray]:
    """`batch_rollout` on the MjData given, one a start."""
    physics = env.physics
    n_sub_steps = int(round(env.control_timestep() / physics.timestep()))
    low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    batch = qpos0.shape[0]
    qpos = np.empty((batch, n_steps + 1, model.nq))
    qvel = np.empty((batch, n_steps + 1, model.nv))
    actions = np.empty((batch, n_steps, model.nu))
    qpos[:, 0], qvel[:, 0] = qpos0, qvel0
    for data, q, v in zip(datas, qpos0, qvel0):
        data.qpos[:], data.qvel[:] = q, v
    views = [(data, data.ctrl, data.qpos, data.qvel) for data in datas]  # made once, not per step
    for step in range(n_steps):
        action = np.clip(policy(observation_vector(qpos[:, step], qvel[:, step])), low, high)
        actions[:, step] = action
        for b, (data, ctrl, data_qpos, data_qvel) in enumerate(views):
            ctrl[:] = action[b]
            for _ in range(n_sub_steps):
                mujoco.mj_step(model, data)
            qpos[b, step + 1], qvel[b, step + 1] = data_qpos, data_qvel
    rewards = env.task.reward_of_states(wrap_angle(qpos[:, 1:]), qvel[:, 1:])
    return {"qpos": qpos, "qvel": qvel, "actions": actions, "rewards": rewards}
