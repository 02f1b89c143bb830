"""The paper's critic (Sec. III-B): one NGnet Q(x, u) trained toward (13).

On-line at each decision step toward r + gamma^k Q(x', Omega(x')) (13); between episodes
`replay_sweeps` shuffled passes over the episode toward lambda-returns (lambda = 0: (13)).
"""

from __future__ import annotations

import numpy as np

from emrl.config import AgentConfig
from emrl.critics.common import NGnetCritic, lambda_returns, predict
from emrl.ngnet import NGnet


class QCritic(NGnetCritic):
    """Q(x, u) as one NGnet on the scaled (x, u)."""

    has_value = False

    def __init__(self, config: AgentConfig, torque_limit: float):
        super().__init__(config, torque_limit)
        self.q_net = NGnet(self.inputs.features.dim + 1, 1, config.ngnet("critic_net"))

    def q(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Q(x, u) for states (T, S) and actions (T,) -> (T,)."""
        return predict(self.q_net, self.inputs(states, actions))

    def value(self, states: np.ndarray) -> np.ndarray:
        """Not a kind with a V of its own: the agent reads Q(x, Omega(x))."""
        raise TypeError("the q critic has no V(x) of its own")

    def _fit(self, states, actions, targets) -> None:
        self.q_net.partial_fit(self.inputs(states, actions), np.reshape(targets, (-1, 1)),
                               batch_size=self.config.replay_batch)

    def step(self, state, action, reward: float, discount: float, next_state, omega) -> None:
        """On-line learning at one decision step toward (13)."""
        next_state = np.atleast_2d(next_state)
        target = reward + discount * self.q(next_state, omega(next_state))[0]  # (13)
        self._fit(np.atleast_2d(state), [action], [target])

    def replay(self, episodes: list[dict[str, np.ndarray]], omega,
               rng: np.random.Generator) -> None:
        """The episode joins the buffer; `replay_sweeps` shuffled passes toward
        lambda-returns over its decision steps (cut where a trajectory ends)."""
        cfg = self.config
        steps = self._begin_replay(episodes)
        trace_lambda = np.where(steps["cut"], 0.0, cfg.trace_lambda)
        for _ in range(cfg.replay_sweeps):
            bootstrap = self.q(steps["next_states"], omega(steps["next_states"]))
            targets = lambda_returns(steps["rewards"], bootstrap, steps["discounts"],
                                     trace_lambda)
            order = rng.permutation(targets.size)
            self._fit(steps["states"][order], steps["actions"][order], targets[order])

    def nets(self) -> dict[str, NGnet]:
        """The critic's net by name."""
        return {"critic_q": self.q_net}
