"""Running a policy through an environment and keeping the trajectory."""

import dataclasses
from typing import Callable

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


def rollout(env: control.Environment, policy: Policy) -> Trajectory:
    """Runs `policy` for one episode of `env` from its reset state."""
    physics = env.physics
    time_step = env.reset()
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
