"""Q(x, u) = R^(x, u) + gamma^k V(x^'(x, u)): an NGnet V and an NGnet model [here].

The model maps (x, u) to the held action's outcome (x' - x, R), learned by on-line EM from the
buffer's transitions. A smooth, deterministic map is far easier for an NGnet than the
advantage, whose slope in u is a small difference of values; the slope of this Q in u is V's
gradient along the learned dynamics (Doya 2000, whose value-gradient policy uses a learned
NGnet model too).
"""

from __future__ import annotations

import numpy as np

from emrl.config import AgentConfig
from emrl.critics.common import NGnetCritic
from emrl.critics.value import ValueNet
from emrl.ngnet import NGnet
from suite.common import wrap_angle


class ModelCritic(NGnetCritic):
    """V(x) and a model of the held action's outcome."""

    has_value = True

    def __init__(self, config: AgentConfig, torque_limit: float):
        super().__init__(config, torque_limit)
        self.v = ValueNet(config, self.inputs)
        widths = None
        if config.model_action_width:  # the state's widths, then u's
            widths = self.inputs.state_widths(config.model_net.init_width) + (
                float(config.model_action_width),)
        self.model_net = NGnet(self.inputs.features.dim + 1, len(config.state_scale) + 1,
                               config.ngnet("model_net", init_width=widths))

    def value(self, states: np.ndarray) -> np.ndarray:
        """V(x), (T,)."""
        return self.v(states)

    def q(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """R^ + gamma^k V(x^'), (T,)."""
        reward, following = self.predict_outcome(states, actions)
        return reward + self.config.gamma ** self.config.hold * self.v(following)

    def predict_outcome(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """The model's discounted reward R (T,) and next state x' (T, S) of holding u from x."""
        states = np.atleast_2d(states)
        if not self.model_net.n_units:
            return np.zeros(states.shape[0]), states
        outputs = self.model_net.predict(self.inputs(states, actions))
        next_states = states + outputs[:, :-1] * self.inputs.state_scale
        angles = self.inputs.features.angles  # observations: angles, then velocities
        next_states[:, :angles] = wrap_angle(next_states[:, :angles])
        return outputs[:, -1] * self.config.hold, next_states

    def _outcomes(self, states, next_states, rewards) -> np.ndarray:
        """The model's targets: (x' - x) / scale, angles wrapped, and R / hold; (T, S + 1)."""
        change = np.atleast_2d(next_states) - np.atleast_2d(states)
        angles = self.inputs.features.angles
        change[:, :angles] = wrap_angle(change[:, :angles])
        return np.concatenate([change / self.inputs.state_scale,
                               np.reshape(rewards, (-1, 1)) / self.config.hold], axis=1)

    def step(self, state, action, reward: float, discount: float, next_state, omega) -> None:
        """On-line: V toward r + gamma^k V(x') (13), the model toward the outcome."""
        state, next_state = np.atleast_2d(state), np.atleast_2d(next_state)
        self.v.step(state, [reward + discount * self.v(next_state)[0]])
        self.model_net.partial_fit(self.inputs(state, [action]),
                                   self._outcomes(state, next_state, [reward]))

    def replay(self, episodes: list[dict[str, np.ndarray]], omega,
               rng: np.random.Generator) -> None:
        """The episode joins the buffer; rounds of a pass of V over the episode
        (`replay_sweeps` of them) and of the model over the buffer (as many as cover
        `model_samples`); then V's `value_replay` buffer passes."""
        cfg = self.config
        steps = self._begin_replay(episodes)
        states, actions, rewards, _, next_states = self.buffer.columns()
        inputs = self.inputs(states, actions)
        outcomes = self._outcomes(states, next_states, rewards)
        passes = -(-cfg.model_samples // rewards.size)
        v_pass = self.v.episode_pass(steps)
        for sweep in range(max(cfg.replay_sweeps, passes)):
            if sweep < cfg.replay_sweeps:
                v_pass(rng)
            if sweep < passes:  # the model: a fixed map, its targets fixed too
                order = rng.permutation(outcomes.shape[0])
                self.model_net.partial_fit(inputs[order], outcomes[order],
                                           batch_size=cfg.model_batch)
        self.v.buffer_passes(self.buffer, rng)

    def nets(self) -> dict[str, NGnet]:
        """The critic's nets by name."""
        return {"critic_v": self.v.net, "critic_model": self.model_net}
