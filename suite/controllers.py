"""Reference controllers: an upper anchor for learners, proof that each task is solvable."""

import mujoco
import numpy as np

from suite import acrobot, pendulum

# Pendulum: energy pumping until the pole is within _CATCH_ANGLE of the upright, then LQR.
_CATCH_ANGLE = 0.4  # rad
_PENDULUM_Q = np.diag([1.0, 0.1])
_PENDULUM_R = np.array([[0.01]])
# Acrobot: LQR on the model linearised at the upright, saturated at the torque limit.
_ACROBOT_Q = np.diag([10.0, 10.0, 0.1, 0.1])
_ACROBOT_R = np.array([[10.0]])


def linearize(physics, n_sub_steps: int, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Returns (A, B) of one control step at the physics' state, by central differences."""
    model = physics.model.ptr
    nq = model.nq
    x0 = np.concatenate([physics.data.qpos, physics.data.qvel])
    u0 = physics.data.ctrl.copy()
    data = mujoco.MjData(model)

    def step(x, u):
        data.qpos[:], data.qvel[:], data.ctrl[:] = x[:nq], x[nq:], u
        for _ in range(n_sub_steps):
            mujoco.mj_step(model, data)
        return np.concatenate([data.qpos, data.qvel])

    def jacobian(f, z):
        columns = [(f(z + eps * e) - f(z - eps * e)) / (2 * eps) for e in np.eye(z.size)]
        return np.stack(columns, axis=1)

    return jacobian(lambda x: step(x, u0), x0), jacobian(lambda u: step(x0, u), u0)


def dlqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
         max_iter: int = 100_000, tol: float = 1e-12) -> np.ndarray:
    """Returns the gain K of u = -K x for the discrete-time LQR, by Riccati iteration."""
    p = q.copy()
    for _ in range(max_iter):
        gain = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        p_next = q + a.T @ p @ (a - b @ gain)
        if np.max(np.abs(p_next - p)) <= tol * max(1.0, np.max(np.abs(p))):
            return gain
        p = p_next
    raise RuntimeError("Riccati iteration did not converge")


def _upright_gain(physics, n_sub_steps: int, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """LQR gain at the upright equilibrium, in (angles, velocities) coordinates."""
    with physics.reset_context():
        physics.data.qpos[:] = 0.0
        physics.data.qvel[:] = 0.0
        physics.data.ctrl[:] = 0.0
    a, b = linearize(physics, n_sub_steps)
    return dlqr(a, b, q, r)


class PendulumSwingUp:
    """Energy-pumping swing-up (bang-bang on the energy error), LQR near the upright."""

    def __init__(self, env):
        """Builds the controller from the model of a `pendulum.swingup` environment."""
        physics = env.physics
        n_sub_steps = int(round(env.control_timestep() / physics.timestep()))
        self.umax = physics.torque_limit()
        mass = physics.named.model.body_mass["pole"]
        length = physics.named.model.body_ipos["pole"][2]
        gravity = -physics.model.opt.gravity[2]
        self.inertia = physics.named.model.body_inertia["pole"][1] + mass * length**2
        self.mgl = mass * gravity * length
        self.gain = _upright_gain(physics, n_sub_steps, _PENDULUM_Q, _PENDULUM_R)

    def energy(self, angle, velocity):
        """Mechanical energy, zero at rest upright."""
        return 0.5 * self.inertia * velocity**2 + self.mgl * (np.cos(angle) - 1.0)

    def batch(self, observations: np.ndarray) -> np.ndarray:
        """Torques (B, 1) for observation vectors (B, 2) of (angle, velocity)."""
        angle, velocity = observations[:, 0], observations[:, 1]
        balance = -(np.stack([angle, velocity], axis=1) @ self.gain.T)[:, 0]
        direction = np.where(velocity != 0.0, np.sign(velocity), 1.0)
        pump = -self.umax * direction * np.sign(self.energy(angle, velocity))
        torque = np.where(np.abs(angle) < _CATCH_ANGLE, balance, pump)
        return np.clip(torque, -self.umax, self.umax)[:, None]

    def __call__(self, observation) -> np.ndarray:
        """Returns the torque for a `pendulum.swingup` observation."""
        vector = np.array([[observation["angle"][0], observation["velocity"][0]]])
        return self.batch(vector)[0]


class AcrobotLQR:
    """LQR on the acrobot linearised at the upright, saturated at the torque limit."""

    def __init__(self, env):
        """Builds the controller from the model of an `acrobot.balance` environment."""
        physics = env.physics
        n_sub_steps = int(round(env.control_timestep() / physics.timestep()))
        self.umax = physics.torque_limit()
        self.gain = _upright_gain(physics, n_sub_steps, _ACROBOT_Q, _ACROBOT_R)

    def batch(self, observations: np.ndarray) -> np.ndarray:
        """Torques (B, 1) for observation vectors (B, 4) of (angles, velocities)."""
        return np.clip(-(observations @ self.gain.T), -self.umax, self.umax)

    def __call__(self, observation) -> np.ndarray:
        """Returns the elbow torque for an `acrobot.balance` observation."""
        state = np.concatenate([observation["angles"], observation["velocities"]])
        return self.batch(state[None])[0]


def zero_policy(env):
    """Returns a policy that applies no torque."""
    size = env.action_spec().shape[0]
    return lambda observation: np.zeros(size)


def reference_policy(env):
    """Returns the reference controller of `env`'s domain."""
    physics = env.physics
    if isinstance(physics, pendulum.Physics):
        return PendulumSwingUp(env)
    if isinstance(physics, acrobot.Physics):
        return AcrobotLQR(env)
    raise ValueError(f"no reference controller for physics {type(physics).__name__}")
