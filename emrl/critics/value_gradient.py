"""The value-gradient critic [here]: Q(x, u) = R^(x, u) + gamma^k V(x^'(x, u)) about the upright.

Both parts are least squares on the critic's buffer of decision transitions (x, u, R,
gamma^k, x'), refitted after every episode:
- an affine model of the held action, x' affine and R quadratic in (x, u), from the
  transitions whose angles are all within `MODEL_ANGLE` rad;
- a field dV/dx linear in x, learned by dual heuristic programming (DHP; Werbos 1992):
  `DHP_ROUNDS` rounds of value iteration on dV/dx at the buffer's states within
  `value_gradient_near` (scaled) of the upright, toward dR/dx + gamma^k (dx'/dx)' dV/dx(x')
  with u the soft-max (14) target mean of the current Q; dV/dx = 0 past a fall (terminal).
A fit is discarded for the last one where the rounds diverge (their largest coefficient grows
more than `GROWTH` times over `GROWTH_ROUNDS` rounds), where it ends above `BOUND`, or where its
own soft-max policy, fitted affine at those states, leaves the model's linear closed loop
unstable. Q's differences along u are the field's integral along the model's line of
outcomes, which is all the soft-max sees. Why and how it was measured:
docs/decisions/27-value-gradient-critic.md and 28-dhp-guards.md.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from emrl.config import AgentConfig
from emrl.critics import quadrature_grid, softmax_policy
from emrl.critics.common import NetInputs, TransitionBuffer, joined_steps

MIN_STATES = 50  # no fit while fewer buffer states are within value_gradient_near
MODEL_ANGLE = 0.25  # rad: the affine model's transitions have every angle within this
DHP_ROUNDS = 100  # value-iteration rounds of each fit
GROWTH_ROUNDS = 10  # divergence compares the largest coefficient over windows this long
GROWTH = 2.0  # a fit whose last window's largest coefficient is more than this times the one
# before it is diverging
BOUND = 1e6  # a fit whose largest coefficient ends above this is discarded


class Quadratic:
    """f(x) = c + g.w + w.H w / 2 of the scaled input w = x / scale, H symmetric."""

    def __init__(self, scale: np.ndarray, constant: float, linear: np.ndarray,
                 hessian: np.ndarray):
        self.scale = np.asarray(scale, dtype=float)
        self.constant, self.linear = float(constant), np.asarray(linear, dtype=float)
        self.hessian = np.asarray(hessian, dtype=float)

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """f at inputs (N, D) -> (N,)."""
        w = np.atleast_2d(inputs) / self.scale
        return self.constant + w @ self.linear + 0.5 * np.einsum("nd,de,ne->n", w,
                                                                 self.hessian, w)

    def gradient(self, inputs: np.ndarray) -> np.ndarray:
        """df/dx at inputs (N, D) -> (N, D), in the inputs' own units."""
        w = np.atleast_2d(inputs) / self.scale
        return (self.linear + w @ self.hessian) / self.scale

    @classmethod
    def fit_values(cls, inputs: np.ndarray, targets: np.ndarray,
                   scale: np.ndarray) -> Quadratic:
        """Least squares on values: the monomials of w up to degree 2."""
        w = np.atleast_2d(inputs) / scale
        rows, cols = np.triu_indices(w.shape[1])
        design = np.concatenate([np.ones((w.shape[0], 1)), w, w[:, rows] * w[:, cols]],
                                axis=1)
        coefficients = np.linalg.lstsq(design, targets, rcond=None)[0]
        size = w.shape[1]
        hessian = np.zeros((size, size))
        hessian[rows, cols] = coefficients[1 + size:]
        hessian = hessian + hessian.T  # w_a w_b (a < b) is H_ab; w_a^2 / 2 is H_aa / 2
        return cls(scale, coefficients[0], coefficients[1:1 + size], hessian)


class LinearField:
    """A gradient field dV/dx = [1, w] C, linear in the scaled state w = x / scale, 0 at
    fallen states (V is flat past a fall: terminal); not constrained to be a gradient (C's
    linear part need not be symmetric), so V is read along paths (`along`)."""

    def __init__(self, inputs: NetInputs, coefficients: np.ndarray):
        self.inputs = inputs
        self.scale = inputs.state_scale
        self.coefficients = np.asarray(coefficients, dtype=float)  # (S + 1, S)

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """dV/dx at states (N, S) -> (N, S)."""
        states = np.atleast_2d(states)
        field = self.coefficients[0] + (states / self.scale) @ self.coefficients[1:]
        return np.where(self.inputs.fallen(states)[:, None], 0.0, field)

    @classmethod
    def fit(cls, inputs: NetInputs, states: np.ndarray, gradients: np.ndarray) -> LinearField:
        """Least squares of the field on `gradients` (N, S) at `states`."""
        return cls(inputs, np.linalg.pinv(cls.design(states, inputs.state_scale)) @ gradients)

    @staticmethod
    def design(states: np.ndarray, scale: np.ndarray) -> np.ndarray:
        """The least-squares design [1, w] at states, (N, S + 1)."""
        w = np.atleast_2d(states) / scale
        return np.concatenate([np.ones((w.shape[0], 1)), w], axis=1)

    def along(self, line: Line, length: np.ndarray) -> np.ndarray:
        """The integral of the field along `line`, v from 0 to `length` (signed), (N,): exact,
        as the field is linear in v where the line is not fallen, and 0 elsewhere."""
        linear = self.coefficients[1:]
        slope_0 = ((self.coefficients[0] + line.scaled_start @ linear) * line.direction).sum(
            axis=1)
        slope_1 = ((line.scaled_direction @ linear) * line.direction).sum(axis=1)

        def primitive(v):
            return slope_0 * v + 0.5 * slope_1 * v * v
        return (primitive(np.clip(length, line.low, line.high))
                - primitive(np.clip(np.zeros_like(length), line.low, line.high)))


@dataclasses.dataclass(frozen=True)
class Line:
    """Lines x(v) = start + v direction, (N, S) each, scaled by the state scale, and the
    interval of v (low, high) where every angle is within +-`limit` (all of it for a limit
    of 0; an empty interval is one point): what a field's integral along them needs, kept
    for fields fitted one after another."""

    start: np.ndarray
    direction: np.ndarray
    scaled_start: np.ndarray
    scaled_direction: np.ndarray
    low: np.ndarray
    high: np.ndarray

    @classmethod
    def of(cls, start: np.ndarray, direction: np.ndarray, scale: np.ndarray,
           limit: float) -> Line:
        """The lines from `start` along `direction`, unfallen within +-`limit` rad."""
        start, direction = np.atleast_2d(start), np.atleast_2d(direction)
        low, high = np.full(start.shape[0], -np.inf), np.full(start.shape[0], np.inf)
        if limit > 0:
            angles = start.shape[1] // 2
            with np.errstate(divide="ignore", invalid="ignore"):
                ends = (np.stack([-limit - start[:, :angles], limit - start[:, :angles]])
                        / direction[:, :angles])
            still = direction[:, :angles] == 0  # a constant angle: in or out everywhere
            inside = np.abs(start[:, :angles]) <= limit
            low = np.max(np.where(still, np.where(inside, -np.inf, np.inf), ends.min(axis=0)),
                         axis=1, initial=-np.inf)
            high = np.min(np.where(still, np.where(inside, np.inf, -np.inf),
                                   ends.max(axis=0)), axis=1, initial=np.inf)
        return cls(start, direction, start / scale, direction / scale, low,
                   np.maximum(low, high))


class AffineModel:
    """The held action's outcome: x' = x + [1, w] C and R quadratic, w = (x, u) scaled."""

    def __init__(self, change: np.ndarray, reward: Quadratic):
        self.change, self.reward = np.asarray(change, dtype=float), reward
        size = self.change.shape[1]
        # dx'_s / dx_k = delta_ks + C[1 + k, s] / scale_k, the same everywhere
        self.state_slope = np.eye(size) + self.change[1:1 + size] / reward.scale[:size, None]
        self.action_direction = self.change[-1] / reward.scale[-1]  # dx' / du

    @classmethod
    def fit(cls, transitions: np.ndarray, state_scale: np.ndarray, torque_limit: float,
            angle: float) -> AffineModel | None:
        """Least squares on the transitions (x, u, R, gamma^k, x') whose angles are all
        within `angle`; None with fewer of them than the model's coefficients."""
        size = state_scale.size
        states = transitions[:, :size]
        rows = np.abs(states[:, :size // 2]).max(axis=1) <= angle
        inputs = transitions[rows, :size + 1]
        scale = np.append(state_scale, torque_limit)
        if rows.sum() < (size + 2) * (size + 3) // 2:
            return None
        design = np.concatenate([np.ones((inputs.shape[0], 1)), inputs / scale], axis=1)
        change = np.linalg.lstsq(design, transitions[rows, size + 3:] - inputs[:, :size],
                                 rcond=None)[0]
        return cls(change, Quadratic.fit_values(inputs, transitions[rows, size + 1], scale))

    def outcome(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """R^ (N,) and x^' (N, S) of holding u (N,) from x (N, S)."""
        inputs = np.concatenate([states, np.reshape(actions, (-1, 1))], axis=1)
        scaled = inputs / self.reward.scale
        following = states + self.change[0] + scaled @ self.change[1:]
        return self.reward(inputs), following

    def reward_slope(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """dR^/dx at (x, u), (N, S)."""
        inputs = np.concatenate([states, np.reshape(actions, (-1, 1))], axis=1)
        return self.reward.gradient(inputs)[:, :states.shape[1]]


class ValueGradientCritic:
    """Q(x, u) from an affine model and a DHP-learned linear dV/dx (module docstring), no
    NGnets; it learns between episodes only. Q = 0 until the buffer has
    MIN_STATES states near the upright."""

    has_value = True

    def __init__(self, config: AgentConfig, torque_limit: float):
        """An unfitted critic (Q = 0) with an empty buffer."""
        self.config = config
        self.inputs = NetInputs(config, torque_limit)
        self.state_scale, self.torque_limit = self.inputs.state_scale, float(torque_limit)
        self.buffer = TransitionBuffer(len(config.state_scale), config.buffer_size)
        self.model: AffineModel | None = None
        self.field: LinearField | None = None

    @property
    def ready(self) -> bool:
        """Whether the critic has been fitted (else Q and V read 0)."""
        return self.field is not None

    def value(self, states: np.ndarray) -> np.ndarray:
        """V(x), (N,): the field's integral along the straight line from the upright (V = 0
        there; the level of V is not learned)."""
        states = np.atleast_2d(states)
        if not self.ready:
            return np.zeros(states.shape[0])
        line = Line.of(np.zeros_like(states), states, self.state_scale, self.config.fall_angle)
        return self.field.along(line, np.ones(states.shape[0]))

    def q(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Q(x, u) = R^(x, u) + gamma^k V(x^'(x, u)), (N,), V read as V(x^'(x, 0)) plus the
        field's integral along the model's line of outcomes x^'(x, v), v from 0 to u."""
        states = np.atleast_2d(states)
        if not self.ready:
            return np.zeros(states.shape[0])
        actions = np.reshape(actions, -1)
        rewards, start = _rewards_and_starts(self.model, states, actions)
        return rewards + self.config.gamma ** self.config.hold * (
            self.field.along(_outcome_lines(self.model, start, self.config), actions)
            + self.value(start))

    def step(self, state, action, reward: float, discount: float, next_state, omega) -> None:
        """No on-line learning (the config requires online_critic=false)."""
        raise ValueError("the value-gradient critic learns between episodes only")

    def replay(self, episodes: list[dict[str, np.ndarray]], omega,
               rng: np.random.Generator) -> None:
        """Between episodes: the episode's transitions join the buffer, then `fit`."""
        self.buffer.extend(joined_steps(episodes, self.config))
        self.fit()

    def fit(self) -> None:
        """Refits the model and the field on the buffer's transitions (x, u, R, gamma^k, x');
        keeps the last fit while too few states are near the upright."""
        near = self.near_states()
        if near.shape[0] < MIN_STATES:
            return
        model = AffineModel.fit(self.buffer.data, self.state_scale, self.torque_limit,
                                MODEL_ANGLE)
        if model is None:
            return
        field = self._dual_heuristic(model, near)
        if field is not None:
            self.model, self.field = model, field

    def near_states(self) -> np.ndarray:
        """The buffer's states within `value_gradient_near` of the upright: DHP's states."""
        return near_upright(self.buffer.data[:, :self.state_scale.size], self.state_scale,
                            self.config.value_gradient_near)

    def _dual_heuristic(self, model: AffineModel, states: np.ndarray) -> LinearField | None:
        """`DHP_ROUNDS` rounds of DHP value iteration at `states`, from dV/dx = 0; None if
        they diverge, end above `BOUND` or leave the model's closed loop unstable."""
        cfg = self.config
        discount = cfg.gamma ** cfg.hold
        grid = quadrature_grid(self.torque_limit, cfg.quadrature_points)
        grid_actions = np.tile(grid, states.shape[0])  # the model's, fixed: outcomes once
        rewards, start = _rewards_and_starts(model, np.repeat(states, grid.size, axis=0),
                                             grid_actions)
        solve = np.linalg.pinv(LinearField.design(states, self.state_scale))
        outcomes = _outcome_lines(model, start, cfg)  # the same lines every round

        def target_actions(field: LinearField) -> np.ndarray:
            """u of (14), held: the soft-max mean of Q on the grid at `states`."""
            # Q on the grid but for V(x^'(x, 0)), a constant per state the soft-max ignores
            q = (rewards + discount * field.along(outcomes, grid_actions)).reshape(
                -1, grid.size)
            return softmax_policy(q, cfg.temperature) @ grid

        field = LinearField(self.inputs, np.zeros((states.shape[1] + 1, states.shape[1])))
        sizes = np.empty(DHP_ROUNDS)  # the field's largest coefficient
        for round_ in range(DHP_ROUNDS):
            actions = target_actions(field)
            _, after = model.outcome(states, actions)
            field = LinearField(self.inputs, solve @ (  # DHP
                model.reward_slope(states, actions)
                + discount * field(after) @ model.state_slope.T))
            sizes[round_] = np.abs(field.coefficients).max()
        window = GROWTH_ROUNDS
        if not (np.isfinite(field.coefficients).all() and sizes[-window:].max()
                <= GROWTH * sizes[-2 * window:-window].max()):
            return None  # diverging: no action holds the model's closed loop under discount
        if not sizes[-1] <= BOUND:
            return None  # huge, though perhaps not growing (or not finite)
        if not closed_loop_radius(model, states, target_actions(field)) < 1.0:
            return None  # its own policy does not hold the model's closed loop
        return field

    # ----------------------------------------------------------------- files
    def nets(self) -> dict:
        """No NGnets."""
        return {}

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The buffer and, once fitted, the coefficients ("critic_value_gradient/...")."""
        arrays = {"critic_buffer": self.buffer.data}
        if self.ready:
            parts = {"change": self.model.change, "reward_constant": self.model.reward.constant,
                     "reward_linear": self.model.reward.linear,
                     "reward_hessian": self.model.reward.hessian,
                     "field": self.field.coefficients}
            arrays.update({f"critic_value_gradient/{key}": np.asarray(value)
                           for key, value in parts.items()})
        return arrays

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Inverse of `state_arrays`."""
        self.buffer.data = np.array(arrays["critic_buffer"], dtype=float)
        prefix = "critic_value_gradient/"
        if prefix + "field" not in arrays:
            return
        part = {key[len(prefix):]: np.asarray(value, dtype=float)
                for key, value in arrays.items() if key.startswith(prefix)}
        scale = np.append(self.state_scale, self.torque_limit)
        reward = Quadratic(scale, part["reward_constant"], part["reward_linear"],
                           part["reward_hessian"])
        self.model = AffineModel(part["change"], reward)
        self.field = LinearField(self.inputs, part["field"])


def near_upright(states: np.ndarray, scale: np.ndarray, radius: float) -> np.ndarray:
    """The states (N, S) within `radius` of the upright, |x / state_scale| <= radius."""
    return states[np.linalg.norm(states / scale, axis=1) <= radius]


def closed_loop_radius(model: AffineModel, states: np.ndarray, actions: np.ndarray) -> float:
    """The spectral radius of the model's closed loop, x' - x* ~ (state_slope + K b')' (x -
    x*), under u = k + K x fitted to `actions` (N,) at `states` (N, S) by least squares, b
    the model's dx'/du: below 1, the policy holds the model's linearised loop; inf for
    actions not finite."""
    if not np.isfinite(actions).all():
        return np.inf
    design = np.concatenate([np.ones((states.shape[0], 1)), states], axis=1)
    gain = np.linalg.lstsq(design, actions, rcond=None)[0][1:]
    loop = model.state_slope + np.outer(gain, model.action_direction)
    return float(np.abs(np.linalg.eigvals(loop)).max())


def _rewards_and_starts(model: AffineModel, states: np.ndarray,
                        actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The model's R^(x, u) (N,) and x^'(x, 0) (N, S), where its line of outcomes starts."""
    rewards, _ = model.outcome(states, actions)
    _, start = model.outcome(states, np.zeros_like(actions))
    return rewards, start


def _outcome_lines(model: AffineModel, start: np.ndarray, config: AgentConfig) -> Line:
    """The model's lines of outcomes x^'(x, v), v the held action, from x^'(x, 0) (N, S)."""
    return Line.of(start, np.broadcast_to(model.action_direction, start.shape),
                   np.asarray(config.state_scale, float), config.fall_angle)
