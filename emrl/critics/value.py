"""V(x), the `v_model` critic's NGnet on the state, and its learning."""

from __future__ import annotations

import numpy as np

from emrl.config import AgentConfig
from emrl.critics.common import NetInputs, lambda_returns, predict
from emrl.ngnet import NGnet


class ValueNet:
    """V(x) as an NGnet on the scaled state; 0 at fallen states (terminal)."""

    def __init__(self, config: AgentConfig, inputs: NetInputs):
        self.config, self.inputs = config, inputs
        widths = inputs.state_widths(config.critic_net.init_width)  # critic_net's, without u
        self.net = NGnet(inputs.features.dim, 1, config.ngnet("critic_net", init_width=widths))

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """V(x), (T,)."""
        value = predict(self.net, self.inputs.features(states))
        if self.inputs.fall_angle > 0:
            value[self.inputs.fallen(states)] = 0.0
        return value

    def step(self, states: np.ndarray, targets) -> None:
        """On-line EM steps toward `targets`, one a sample."""
        self.net.partial_fit(self.inputs.features(states), np.reshape(targets, (-1, 1)))

    def episode_pass(self, steps: dict[str, np.ndarray]):
        """A function making, each time it is called with the generator, one shuffled pass over
        the episode's control steps toward lambda-returns (lambda per step
        trace_lambda^(1/hold)), cut where a trajectory ends; the inputs are computed once."""
        cfg = self.config
        scaled = self.inputs.features(steps["fine_states"])
        step_lambda = np.where(steps["fine_cut"], 0.0, cfg.trace_lambda ** (1.0 / cfg.hold))

        def one_pass(rng: np.random.Generator) -> None:
            targets = lambda_returns(steps["fine_rewards"], self(steps["fine_next_states"]),
                                     steps["fine_discounts"], step_lambda)
            order = rng.permutation(targets.size)
            self.net.partial_fit(scaled[order], targets[order, None],
                                 batch_size=cfg.replay_batch)
        return one_pass

    def buffer_passes(self, buffer, rng: np.random.Generator) -> None:
        """`value_replay` shuffled passes over the buffer toward R + gamma^k V(x')."""
        states, _, rewards, discounts, next_states = buffer.columns()
        scaled = self.inputs.features(states)
        for _ in range(self.config.value_replay):
            order = rng.permutation(rewards.size)
            targets = rewards + discounts * self(next_states)
            self.net.partial_fit(scaled[order], targets[order, None],
                                 batch_size=self.config.replay_batch)
