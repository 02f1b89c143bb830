"""Shared pieces of the suite's domains: model files, action checks, a faster step."""

import math
from importlib import resources

import mujoco
import numpy as np
from dm_control.mujoco import Physics as _MujocoPhysics

CONTROL_TIMESTEP = 0.01  # seconds between actions, as in the paper (Sec. IV)


def read_model(filename: str) -> str:
    """Returns the MJCF text of a model shipped in `suite.models`."""
    return resources.files("suite.models").joinpath(filename).read_text()


def wrap_angle(angle):
    """Wraps angles to [-pi, pi)."""
    return np.mod(np.asarray(angle) + np.pi, 2 * np.pi) - np.pi


def wrap_scalar(angle: float) -> float:
    """Wraps one angle to [-pi, pi): `wrap_angle`'s value to the bit, without NumPy's cost of
    a call (it runs twice a control step)."""
    return (float(angle) + math.pi) % (2 * math.pi) - math.pi


def angles_beyond(states, angles: int, limit: float):
    """Whether one of the first `angles` entries of an observation vector (S,) or of each row
    of (T, S) is beyond +-`limit` rad (never when `limit` is 0): a bool, or a (T,) array."""
    if limit <= 0:
        return False if np.ndim(states) == 1 else np.zeros(len(states), bool)
    beyond = (np.abs(np.atleast_2d(states)[:, :angles]) > limit).any(axis=1)
    return beyond if np.ndim(states) > 1 else bool(beyond[0])


def joint_addresses(physics, joints) -> tuple[np.ndarray, np.ndarray]:
    """qpos and qvel addresses of hinge `joints`: looked up once, since named indexing costs
    about 10 us a call, several times a control step."""
    ids = [physics.model.name2id(name, "joint") for name in joints]
    return physics.model.jnt_qposadr[ids].copy(), physics.model.jnt_dofadr[ids].copy()


def checked_action(action, size: int) -> np.ndarray:
    """Returns `action` as a float array of shape (size,), or raises ValueError."""
    array = np.asarray(action, dtype=float)
    if array.shape != (size,):
        raise ValueError(f"action must have shape ({size},), got shape {array.shape}")
    if not all(map(math.isfinite, array.tolist())):  # a few values: cheaper than NumPy's
        raise ValueError(f"action must be finite, got {array.tolist()}")
    return array


class Physics(_MujocoPhysics):
    """dm_control's Physics, with its step for RK4 models and its control in fewer Python
    calls, and the state's arrays at hand (`qpos`, `qvel`)."""

    def _reload_from_data(self, data) -> None:
        super()._reload_from_data(data)
        self._pointers = (self.model.ptr, self.data.ptr)
        self._rk4 = self.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4.value
        self._ctrl = self.data.ctrl
        self.qpos, self.qvel = self.data.qpos, self.data.qvel  # views of MuJoCo's arrays

    def set_control(self, control) -> None:
        """Sets the actuators' control signal, as dm_control's `set_control`."""
        np.copyto(self._ctrl, control)

    def step(self, nstep: int = 1) -> None:
        """dm_control's step: with RK4, mj_step and then mj_step1 (the fields that depend on
        position and velocity brought up to date), and its check for MuJoCo's warnings. The
        same MuJoCo calls, ~8 us a call cheaper: the model's integrator is looked up once,
        and the warnings are compared as bytes, dm_control's check run only when they grew."""
        if not (self._rk4 and getattr(self, "legacy_step", True)):
            super().step(nstep)
            return
        before = self._warnings.tobytes()
        mujoco.mj_step(*self._pointers, nstep)
        mujoco.mj_step1(*self._pointers)
        if self._warnings.tobytes() != before:
            self._report_warnings(before)

    def _report_warnings(self, before: bytes) -> None:
        """dm_control's own report of warnings new since `before` (the counts as bytes): it
        raises PhysicsError, or logs them inside `suppress_physics_errors`."""
        after = self._warnings.copy()
        self._warnings[:] = np.frombuffer(before, dtype=after.dtype)
        with self.check_invalid_state():  # it reads the counts before, then after
            self._warnings[:] = after
