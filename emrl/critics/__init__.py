"""The critic kinds (Sec. III-B and this project's), behind one interface, `Critic`.

- `q` [paper]: one NGnet Q(x, u) trained toward (13) on-line and lambda-returns in replay.
- `v_model`: Q = R^(x, u) + gamma^k V(x^'(x, u)), an NGnet V and an NGnet model of the held
  action's outcome.
- `value_gradient`: no NGnets; an affine model and a linear dV/dx by DHP, about the upright.

`make_critic(config, torque_limit)` builds the kind `config.critic` names. Every kind keeps
the same `TransitionBuffer` of decision transitions, whose states the actor is fitted at.
"""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from emrl.config import AgentConfig
from emrl.critics.common import TransitionBuffer
from emrl.ngnet import NGnet

Policy = Callable[[np.ndarray], np.ndarray]  # states (T, S) -> actions (T,)


class Critic(Protocol):
    """What the agent and the actors use of a critic."""

    buffer: TransitionBuffer
    has_value: bool  # whether `value` is the critic's own V(x)
    ready: bool  # whether Q is there for the actor to learn from

    def q(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Q(x, u) for states (T, S) and actions (T,) -> (T,)."""

    def value(self, states: np.ndarray) -> np.ndarray:
        """V(x), (T,), for kinds with `has_value`."""

    def step(self, state, action, reward: float, discount: float, next_state,
             omega: Policy) -> None:
        """On-line learning at one decision step (III-D 1-3)."""

    def replay(self, episodes: list[dict[str, np.ndarray]], omega: Policy,
               rng: np.random.Generator) -> None:
        """Learning between episodes from the episode's trajectories (`Episode.arrays`)."""

    def nets(self) -> dict[str, NGnet]:
        """The critic's NGnets by name."""

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything the critic holds, its nets included, as arrays for agent.npz."""

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Inverse of `state_arrays`."""


def make_critic(config: AgentConfig, torque_limit: float) -> Critic:
    """The critic of kind `config.critic`, with no units and an empty buffer."""
    from emrl.critics import q, v_model, value_gradient

    kinds = {"q": q.QCritic, "v_model": v_model.ModelCritic,
             "value_gradient": value_gradient.ValueGradientCritic}
    return kinds[config.critic](config, torque_limit)


def q_grid(critic: Critic, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Q at every pair of states (T, S) and action values (J,) -> (T, J)."""
    states = np.atleast_2d(states)
    rows, points = states.shape[0], actions.size
    tiled = np.repeat(states, points, axis=0)
    return critic.q(tiled, np.tile(actions, rows)).reshape(rows, points)


def action_gradient(critic: Critic, states: np.ndarray, actions: np.ndarray,
                    torque_limit: float) -> np.ndarray:
    """dQ/du by central differences of 5% of the torque range, (T,)."""
    step = 0.05 * torque_limit
    actions = np.asarray(actions, dtype=float).reshape(-1)
    return (critic.q(states, actions + step) - critic.q(states, actions - step)) / (2 * step)


def quadrature_grid(torque_limit: float, points: int) -> np.ndarray:
    """The values of u (J,) at which the soft-max (14) is read: `points` evenly over the
    torque range, both limits included."""
    return np.linspace(-torque_limit, torque_limit, points)


def softmax_policy(q: np.ndarray, temperature: float) -> np.ndarray:
    """The soft-max policy (14) on a grid of u: pi(u_j|x) ~ exp(Q(x, u_j) / T), normalised
    per state, from Q (T, J)."""
    log_pi = q / temperature
    log_pi -= log_pi.max(axis=1, keepdims=True)
    pi = np.exp(log_pi)
    return pi / pi.sum(axis=1, keepdims=True)
