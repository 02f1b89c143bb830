"""Acrobot domain: balancing near the upright (Yoshimoto, Ishii & Sato 2000, Sec. IV)."""

import collections
import functools

import numpy as np
from dm_control.rl import control
from dm_control.suite import base

from suite import common

_DEFAULT_TIME_LIMIT = 10.0  # seconds; chosen here (the paper does not say)
# Reward widths, chosen here: r = exp(-(q1^2 + q2^2)/nu1 - (q1dot^2 + q2dot^2)/nu2).
_DEFAULT_NU1 = 0.5
_DEFAULT_NU2 = 10.0
# "When the initial state is close to the upright": each angle ~ U(-0.05, 0.05) rad, still.
_INITIAL_ANGLE = 0.05
_JOINTS = ("shoulder", "elbow")


def fallen(observations, limit: float):
    """Whether the observation vectors (angles first) have an angle beyond +-`limit` rad."""
    return common.angles_beyond(observations, 2, limit)


def get_model() -> str:
    """Returns the acrobot's MJCF text."""
    return common.read_model("acrobot.xml")


def balance(time_limit: float = _DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None,
            **task_kwargs) -> control.Environment:
    """Returns the balancing task: 10 s episodes, control every 0.01 s."""
    physics = Physics.from_xml_string(get_model())
    task = Balance(random=random, **task_kwargs)
    environment_kwargs = environment_kwargs or {}
    return control.Environment(physics, task, time_limit=time_limit,
                               control_timestep=common.CONTROL_TIMESTEP, **environment_kwargs)


class Physics(common.Physics):
    """Physics of the acrobot with named accessors."""

    @functools.cached_property
    def _joints(self) -> tuple[np.ndarray, np.ndarray]:
        return common.joint_addresses(self, _JOINTS)

    def angles(self) -> np.ndarray:
        """Shoulder angle from the upright and elbow angle, wrapped to [-pi, pi)."""
        return common.wrap_angle(self.qpos[self._joints[0]])

    def velocities(self) -> np.ndarray:
        """Joint angular velocities, rad/s."""
        return self.qvel[self._joints[1]]

    def torque_limit(self) -> float:
        """The elbow motor's torque limit umax."""
        return float(self.named.model.actuator_ctrlrange["torque"][1])

    def set_state_angles(self, angles, velocities) -> None:
        """Puts the links at `angles` with `velocities` and recomputes derived quantities."""
        self.named.data.qpos[list(_JOINTS)] = angles
        self.named.data.qvel[list(_JOINTS)] = velocities
        self.forward()


class Balance(base.Task):
    """Keep the acrobot straight up; reward in [0, 1], highest upright and still."""

    def __init__(self, nu1: float = _DEFAULT_NU1, nu2: float = _DEFAULT_NU2,
                 initial_angle: float = _INITIAL_ANGLE, random=None):
        """Initializes the task; initial angles are drawn from U(-initial_angle, initial_angle)."""
        if not (nu1 > 0 and nu2 > 0):
            raise ValueError(f"nu1 and nu2 must be positive; got nu1={nu1}, nu2={nu2}")
        if not 0 <= initial_angle <= np.pi:
            raise ValueError(f"initial_angle must be in [0, pi]; got {initial_angle}")
        self.nu1, self.nu2, self.initial_angle = float(nu1), float(nu2), float(initial_angle)
        super().__init__(random=random)

    def initialize_episode(self, physics: Physics) -> None:
        """Sets both angles near the upright, both links still."""
        physics.named.data.qpos[list(_JOINTS)] = self.random.uniform(
            -self.initial_angle, self.initial_angle, size=2)
        physics.named.data.qvel[list(_JOINTS)] = 0.0
        super().initialize_episode(physics)

    def before_step(self, action, physics: Physics) -> None:
        """Checks the action, then sets the elbow torque (clipped by MuJoCo)."""
        physics.set_control(common.checked_action(action, physics.model.nu))

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        """Returns both wrapped angles and both angular velocities."""
        obs = collections.OrderedDict()
        obs["angles"] = physics.angles()
        obs["velocities"] = physics.velocities()
        return obs

    def get_reward(self, physics: Physics) -> float:
        """exp(-|q|^2/nu1 - |qdot|^2/nu2) of the state after the step."""
        return float(self.reward_of_states(physics.angles(), physics.velocities()))

    def reward_of_states(self, angles, velocities) -> np.ndarray:
        """The reward of states given as arrays of wrapped angles and velocities (..., 2)."""
        angles, velocities = np.asarray(angles), np.asarray(velocities)
        return np.exp(-(angles**2).sum(axis=-1) / self.nu1
                      - (velocities**2).sum(axis=-1) / self.nu2)
