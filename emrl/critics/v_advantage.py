"""Q(x, u) = V(x) + A(x, u), two NGnets [here].

V learns the behaviour's state value (TD(0) on-line, lambda-returns in replay). A, an NGnet on
(x, u), learns the one-step advantage R + gamma^k V(x') - V(x) over the buffer: over a held
action the plant is deterministic, so this target has no return noise (the advantage view of
Tallec, Blier & Ollivier 2019; Baird 1994).
"""

from __future__ import annotations

import numpy as np

from emrl.config import AgentConfig
from emrl.critics.common import NGnetCritic, predict
from emrl.critics.value import ValueNet
from emrl.ngnet import NGnet


class AdvantageCritic(NGnetCritic):
    """V(x) + A(x, u); A takes critic_net's values."""

    has_value = True

    def __init__(self, config: AgentConfig, torque_limit: float):
        super().__init__(config, torque_limit)
        self.v = ValueNet(config, self.inputs)
        self.a_net = NGnet(self.inputs.features.dim + 1, 1, config.ngnet("critic_net"))

    def value(self, states: np.ndarray) -> np.ndarray:
        """V(x), (T,)."""
        return self.v(states)

    def q(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """V(x) + A(x, u), (T,)."""
        return predict(self.a_net, self.inputs(states, actions)) + self.v(states)

    def step(self, state, action, reward: float, discount: float, next_state, omega) -> None:
        """On-line: V toward r + gamma^k V(x') (13), then A toward the advantage."""
        state, next_state = np.atleast_2d(state), np.atleast_2d(next_state)
        target = reward + discount * self.v(next_state)[0]
        self.v.step(state, [target])
        advantage = reward + discount * self.v(next_state)[0] - self.v(state)[0]
        self.a_net.partial_fit(self.inputs(state, [action]), [advantage])

    def replay(self, episodes: list[dict[str, np.ndarray]], omega,
               rng: np.random.Generator) -> None:
        """The episode joins the buffer; `replay_sweeps` rounds of a pass of V over the
        episode and one of A over the buffer; then V's `value_replay` buffer passes."""
        cfg = self.config
        steps = self._begin_replay(episodes)
        states, actions, rewards, discounts, next_states = self.buffer.columns()
        inputs = self.inputs(states, actions)
        v_pass = self.v.episode_pass(steps)
        for _ in range(cfg.replay_sweeps):
            v_pass(rng)
            order = rng.permutation(rewards.size)
            advantage = rewards + discounts * self.v(next_states) - self.v(states)
            self.a_net.partial_fit(inputs[order], advantage[order, None],
                                   batch_size=cfg.replay_batch)
        self.v.buffer_passes(self.buffer, rng)

    def nets(self) -> dict[str, NGnet]:
        """The critic's nets by name."""
        return {"critic_v": self.v.net, "critic_a": self.a_net}
