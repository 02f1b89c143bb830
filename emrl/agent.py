"""The actor-critic of Sec. III-D: act and learn the critic in an episode, then the actor."""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from emrl.actor import make_actor
from emrl.config import AgentConfig
from emrl.critic import Critic, lambda_returns
from emrl.ngnet import NGnet
from emrl.value_gradient import ValueGradientCritic


@dataclasses.dataclass
class Episode:
    """The saved trajectory X from one start, at decision steps (each action held `hold`)."""

    states: list = dataclasses.field(default_factory=list)  # x(t), one more than actions
    actions: list = dataclasses.field(default_factory=list)
    log_densities: list = dataclasses.field(default_factory=list)  # log P(u|x, theta_0)
    rewards: list = dataclasses.field(default_factory=list)  # discounted within the hold
    discounts: list = dataclasses.field(default_factory=list)  # gamma^(steps held)
    step_states: list = dataclasses.field(default_factory=list)  # every 0.01 s state
    step_rewards: list = dataclasses.field(default_factory=list)  # every 0.01 s reward
    terminal: bool = False  # ended by a fall (AgentConfig.fall_angle), not by the time limit
    time_over: bool = False  # the time limit of the environment's episode was reached

    def arrays(self) -> dict[str, np.ndarray]:
        """The trajectory as arrays."""
        return {"states": np.array(self.states), "actions": np.array(self.actions),
                "log_densities": np.array(self.log_densities),
                "rewards": np.array(self.rewards), "discounts": np.array(self.discounts),
                "step_states": np.array(self.step_states),
                "step_rewards": np.array(self.step_rewards),
                "terminal": np.array(self.terminal)}


def mirrored(data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A trajectory's arrays (`Episode.arrays`) reflected through the upright: its states and
    actions negated, the rest as it was (`AgentConfig.mirror`)."""
    return {**data, **{key: -data[key] for key in ("states", "step_states", "actions")}}


def within_angle(data: dict[str, np.ndarray], angle: float,
                 hold: int) -> list[dict[str, np.ndarray]]:
    """The parts of a trajectory (`Episode.arrays`, actions held `hold` steps) whose decision
    states have the first angle within `angle` of the upright, each a trajectory of its own
    (not terminal unless it ends with the trajectory's fall)."""
    inside = np.abs(data["states"][:-1, 0]) <= angle
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(int), [0]])))
    decisions, fine = data["actions"].size, data["step_rewards"].size
    parts = []
    for start, end in zip(edges[::2], edges[1::2]):
        fine_start, fine_end = hold * start, hold * end if end < decisions else fine
        parts.append({**{key: data[key][start:end]
                         for key in ("actions", "log_densities", "rewards", "discounts")},
                      "states": data["states"][start:end + 1],
                      "step_states": data["step_states"][fine_start:fine_end + 1],
                      "step_rewards": data["step_rewards"][fine_start:fine_end],
                      "terminal": np.array(bool(data["terminal"]) and end == decisions)})
    return parts


def with_reflections(data: list[dict[str, np.ndarray]],
                     config: AgentConfig) -> list[dict[str, np.ndarray]]:
    """The trajectories the critic replays: `data`, then, with `mirror`, their reflections
    (with `mirror_angle` < pi, of their parts within that angle of the upright only)."""
    if not config.mirror:
        return data
    if config.mirror_angle < np.pi:
        data_within = [part for d in data for part in within_angle(d, config.mirror_angle,
                                                                   config.hold)]
    else:
        data_within = data
    return data + [mirrored(d) for d in data_within]


class Agent:
    """On-line EM actor-critic: a critic NGnet for Q and an NGnet actor."""

    def __init__(self, config: AgentConfig, torque_limit: float):
        """A fresh agent: an empty critic and an actor of wide exploration."""
        self.config = config
        self.torque_limit = float(torque_limit)
        self.critic = (ValueGradientCritic if config.value_gradient else Critic)(config,
                                                                                 torque_limit)
        self.actor = make_actor(config, torque_limit)
        self.critic.policy = self.actor.deterministic  # Omega, in the model's lookahead

    def act(self, state: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
        """A stochastic action and its log density under the current actor (III-D 1-1)."""
        return self.actor.act(state, rng)

    def deterministic_policy(self, states: np.ndarray) -> np.ndarray:
        """The deterministic actor Omega(x) for a batch of states, (T, 1)."""
        return self.actor.deterministic(states)[:, None]

    def value(self, states: np.ndarray) -> np.ndarray:
        """The critic's value of states (T,): its own V, or Q(x, Omega(x)) for a Q critic."""
        if self.critic.has_value:
            return self.critic.value(states)
        return self.critic.q(states, self.actor.deterministic(states))

    def critic_step(self, state, action, reward, discount, next_state) -> None:
        """On-line critic learning at one decision step (III-D 1-3), target (13)."""
        self.critic.step(state, action, reward, discount, next_state, self.actor.deterministic)

    def learn_episode(self, episodes: list[Episode],
                      rng: np.random.Generator) -> dict[str, float]:
        """After an episode (its trajectories, one per start): critic replay with
        lambda-returns (with `mirror`, of the trajectories and their reflections), then actor
        learning (III-D 2)."""
        data = [episode.arrays() for episode in episodes]
        self.critic.replay(with_reflections(data, self.config), self.actor.deterministic, rng)
        diagnostics = critic_diagnostics(self.critic, data)
        if not self.critic.ready:  # nothing yet for the actor to learn from
            diagnostics["actor_weight_ess"] = float("nan")
        elif self.config.actor_replay:  # the buffer's states: no actions or densities needed
            states = self.critic.buffer_states(self.config.actor_replay)
            count = 1.0  # how many of the buffer's states each fitted state stands for
            if 0 < self.config.actor_states < states.shape[0]:
                if self.config.actor_states_weighted:
                    count = states.shape[0] / self.config.actor_states
                states = states[rng.choice(states.shape[0], self.config.actor_states,
                                           replace=False)]
            diagnostics.update(self.actor.learn(states, None, None, self.critic, rng, count))
        else:
            diagnostics.update(self.actor.learn(
                np.concatenate([d["states"][:-1] for d in data]),
                np.concatenate([d["actions"] for d in data]),
                np.concatenate([d["log_densities"] for d in data]), self.critic, rng))
        return diagnostics

    # ----------------------------------------------------------------- files
    def nets(self) -> dict[str, NGnet]:
        """All networks of the agent by name."""
        return {**self.critic.nets(), **self.actor.nets()}

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The agent's networks as flat arrays, keys "name/field"."""
        arrays = {}
        for name, net in self.nets().items():
            for key, value in net.state_dict().items():
                arrays[f"{name}/{key}"] = value
        arrays.update(self.critic.state_arrays())
        arrays["agent_config"] = np.array(self.config.to_json())
        arrays["torque_limit"] = np.array(self.torque_limit)
        return arrays

    @classmethod
    def from_state_arrays(cls, arrays: dict[str, np.ndarray]) -> Agent:
        """Inverse of `state_arrays`."""
        config = AgentConfig.from_dict(json.loads(str(arrays["agent_config"])))
        agent = cls(config, float(arrays["torque_limit"]))
        for name, net in agent.nets().items():
            prefix = f"{name}/"
            state = {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}
            restored = NGnet.from_state_dict(state)
            owner = agent.critic if name.startswith("critic") else agent.actor
            attribute = {"critic_q": "q_net", "critic_v": "v_net", "critic_model": "model_net",
                         "actor": "net"}[name]
            setattr(owner, attribute, restored)
        agent.critic.load_state_arrays(arrays)
        return agent


def critic_diagnostics(critic: Critic,
                       trajectories: list[dict[str, np.ndarray]]) -> dict[str, float]:
    """The critic against the episode's own discounted returns (Monte-Carlo, behaviour policy),
    over the first half of each trajectory (one per start), whose returns see far enough."""
    states, actions, returns = [], [], []
    for data in trajectories:
        rewards = data["rewards"]
        horizon = int(np.ceil(rewards.size / 2))
        states.append(data["states"][:horizon])
        actions.append(data["actions"][:horizon])
        returns.append(lambda_returns(rewards, np.zeros_like(rewards), data["discounts"],
                                      1.0)[:horizon])
    returns = np.concatenate(returns)
    q = critic.q(np.concatenate(states), np.concatenate(actions))
    spread = np.std(q) * np.std(returns)
    correlation = float(np.corrcoef(q, returns)[0, 1]) if spread > 0 else 0.0
    return {"critic_mc_correlation": correlation,
            "critic_mc_rmse": float(np.sqrt(np.mean((q - returns) ** 2)))}
