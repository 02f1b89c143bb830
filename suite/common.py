"""Shared pieces of the suite's domains: model files and action checks."""

import math
from importlib import resources

import numpy as np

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
    if not np.isfinite(array).all():
        raise ValueError(f"action must be finite, got {array.tolist()}")
    return array
