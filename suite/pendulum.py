"""Pendulum domain: torque-limited swing-up of Yoshimoto, Ishii & Sato (2000), Sec. IV."""

import collections
import functools

import numpy as np
from dm_control.rl import control
from dm_control.suite import base

from suite import common

_DEFAULT_TIME_LIMIT = 7.0  # seconds, the paper's episode length
# Reward (23) widths; the paper does not give them. Chosen here, measured with the learner
# on tuning seeds 0-3 (emrl reproduce): nu1 = 2 still slopes over the lower half (0.007
# hanging, 0.08 at |q| = 2.2 rad; with nu1 = 1 it is 5e-5 hanging: no slope to follow), and
# is sharp enough at the top that leaning 0.2 rad off the upright costs 2% of the reward (1%
# with nu1 = 4, too little for the critic to see: policies then held the pole 0.23 rad off;
# with 2 they still do so in the dips after they are solved, see docs/decisions/09-reward-width.md).
_DEFAULT_NU1 = 2.0
_DEFAULT_NU2 = 40.0
# "Released from the vicinity of the upright position": q ~ U(-0.3, 0.3) rad, still.
_NEAR_UPRIGHT_ANGLE = 0.3
# init="uniform": q ~ U(-pi, pi), qdot ~ U(-2, 2) rad/s.
_UNIFORM_VELOCITY = 2.0
# init="mixed": each episode, with probability 1/2, near the upright as above, else near
# hanging, q ~ pi + U(-0.3, 0.3), still: both ends of the swing-up, not in the paper.
INITS = ("upright", "bottom", "uniform", "mixed")


def fallen(observations, limit: float):
    """Whether the observation vectors (angles first) have an angle beyond +-`limit` rad."""
    return common.angles_beyond(observations, 1, limit)


def get_model() -> str:
    """Returns the pendulum's MJCF text."""
    return common.read_model("pendulum.xml")


def swingup(time_limit: float = _DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None,
            **task_kwargs) -> control.Environment:
    """Returns the swing-up task: 7 s episodes, control every 0.01 s, reward (23)."""
    physics = Physics.from_xml_string(get_model())
    task = SwingUp(random=random, **task_kwargs)
    environment_kwargs = environment_kwargs or {}
    return control.Environment(physics, task, time_limit=time_limit,
                               control_timestep=common.CONTROL_TIMESTEP, **environment_kwargs)


class Physics(common.Physics):
    """Physics of the pendulum with named accessors."""

    @functools.cached_property
    def _hinge(self) -> tuple[int, int]:
        qpos, qvel = common.joint_addresses(self, ["hinge"])
        return int(qpos[0]), int(qvel[0])

    def angle(self) -> float:
        """Angle of the pole from the upright, wrapped to [-pi, pi)."""
        return common.wrap_scalar(self.qpos[self._hinge[0]])

    def angular_velocity(self) -> float:
        """Angular velocity of the pole, rad/s."""
        return float(self.qvel[self._hinge[1]])

    def torque_limit(self) -> float:
        """The motor's torque limit umax."""
        return float(self.named.model.actuator_ctrlrange["torque"][1])

    def set_state_angles(self, angle: float, velocity: float) -> None:
        """Puts the pole at `angle` with `velocity` and recomputes derived quantities."""
        self.named.data.qpos["hinge"] = angle
        self.named.data.qvel["hinge"] = velocity
        self.forward()


class SwingUp(base.Task):
    """Swing the pendulum up and keep it upright; reward r = exp(-q^2/nu1 - qdot^2/nu2)."""

    def __init__(self, nu1: float = _DEFAULT_NU1, nu2: float = _DEFAULT_NU2,
                 init: str = "upright", random=None):
        """Initializes the task; `init` is one of INITS."""
        if init not in INITS:
            raise ValueError(f"init must be one of {', '.join(INITS)}; got {init!r}")
        if not (nu1 > 0 and nu2 > 0):
            raise ValueError(f"nu1 and nu2 must be positive; got nu1={nu1}, nu2={nu2}")
        self.nu1, self.nu2, self.init = float(nu1), float(nu2), init
        super().__init__(random=random)

    def initialize_episode(self, physics: Physics) -> None:
        """Sets the initial state from the task's distribution."""
        if self.init == "upright":
            angle = self.random.uniform(-_NEAR_UPRIGHT_ANGLE, _NEAR_UPRIGHT_ANGLE)
            velocity = 0.0
        elif self.init == "mixed":
            angle = self.random.uniform(-_NEAR_UPRIGHT_ANGLE, _NEAR_UPRIGHT_ANGLE)
            angle += np.pi if self.random.uniform() < 0.5 else 0.0
            velocity = 0.0
        elif self.init == "bottom":
            angle, velocity = -np.pi, 0.0
        else:
            angle = self.random.uniform(-np.pi, np.pi)
            velocity = self.random.uniform(-_UNIFORM_VELOCITY, _UNIFORM_VELOCITY)
        physics.named.data.qpos["hinge"] = angle
        physics.named.data.qvel["hinge"] = velocity
        super().initialize_episode(physics)

    def before_step(self, action, physics: Physics) -> None:
        """Checks the action, then sets the motor's torque (clipped by MuJoCo)."""
        physics.set_control(common.checked_action(action, physics.model.nu))

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        """Returns the wrapped angle and the angular velocity."""
        obs = collections.OrderedDict()
        obs["angle"] = np.array([physics.angle()])
        obs["velocity"] = np.array([physics.angular_velocity()])
        return obs

    def get_reward(self, physics: Physics) -> float:
        """Reward (23) of the state after the step (on floats: no NumPy arrays to build)."""
        return float(self._reward(physics.angle(), physics.angular_velocity()))

    def reward_of_states(self, angle, velocity) -> np.ndarray:
        """Reward (23) of states given as arrays of wrapped angles and velocities (..., 1)."""
        angle, velocity = np.asarray(angle), np.asarray(velocity)
        return self._reward(angle, velocity).reshape(angle.shape[:-1] if angle.ndim else ())

    def _reward(self, angle, velocity):
        """(23): exp(-q^2/nu1 - qdot^2/nu2), of floats or of arrays."""
        return np.exp(-(angle * angle) / self.nu1 - (velocity * velocity) / self.nu2)
