"""The actor-critic of Sec. III-D: act and learn the critic in an episode, then the actor."""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from emrl.actor import CANDIDATES, make_actor
from emrl.config import AgentConfig
from emrl.critics import Critic, make_critic
from emrl.critics.common import lambda_returns, load_nets, net_arrays
from emrl.ngnet import NGnet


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


class Agent:
    """On-line EM actor-critic: a critic NGnet for Q and an NGnet actor."""

    def __init__(self, config: AgentConfig, torque_limit: float):
        """A fresh agent: an empty critic and an actor of wide exploration."""
        self.config = config
        self.torque_limit = float(torque_limit)
        self.critic = make_critic(config, torque_limit)
        self.actor = make_actor(config, torque_limit)

    def act(self, state: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
        """A stochastic action and its log density under the current actor (III-D 1-1)."""
        return self.actor.act(state, rng)

    def omega(self, states: np.ndarray) -> np.ndarray:
        """The deterministic actor Omega(x) for a batch of states, (T,): the actor's own
        ("mean"), or of its CANDIDATES heaviest units' outputs the one of highest Q(x, u)
        ("critic"); with `late_candidates`, once the critic has replayed more than
        `late_ridge_episode` episodes, of that many heaviest units' outputs: the light units'
        outputs are the ones that can hold the pendulum still off the top (record 50)."""
        cfg = self.config
        if cfg.deterministic == "mean":
            return self.actor.deterministic(states)
        states = np.atleast_2d(states)
        count = CANDIDATES
        if cfg.late_candidates and self.critic.episodes > cfg.late_ridge_episode:
            count = cfg.late_candidates
        candidates = self.actor.candidates(states, count)  # (T, K)
        score = self.critic.q(np.repeat(states, candidates.shape[1], axis=0),
                              candidates.reshape(-1)).reshape(candidates.shape)
        return candidates[np.arange(candidates.shape[0]), score.argmax(axis=1)]

    def deterministic_policy(self, states: np.ndarray) -> np.ndarray:
        """Omega(x) as the evaluation takes a policy, (T, 1)."""
        return self.omega(states)[:, None]

    def value(self, states: np.ndarray) -> np.ndarray:
        """The critic's value of states (T,): its own V, or Q(x, Omega(x)) for a Q critic."""
        if self.critic.has_value:
            return self.critic.value(states)
        return self.critic.q(states, self.omega(states))

    def critic_step(self, state, action, reward, discount, next_state) -> None:
        """On-line critic learning at one decision step (III-D 1-3), target (13)."""
        self.critic.step(state, action, reward, discount, next_state, self.omega)

    def learn_episode(self, episodes: list[Episode],
                      rng: np.random.Generator) -> dict[str, float]:
        """After an episode (its trajectories, one per start): critic replay, then actor
        learning (III-D 2)."""
        data = [episode.arrays() for episode in episodes]
        self.critic.replay(data, self.omega, rng)
        diagnostics = critic_diagnostics(self.critic, data)
        if not self.critic.ready:  # nothing yet for the actor to learn from
            diagnostics["actor_weight_ess"] = float("nan")
        elif self.config.actor_replay:  # the buffer's states: no actions or densities needed
            states = self.critic.buffer.states(self.config.actor_replay)
            count = 1.0  # how many of the buffer's states each fitted state stands for
            if 0 < self.config.actor_states < states.shape[0]:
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

    @property
    def critic_units(self) -> int:
        """Units of the critic's NGnets, all of them."""
        return sum(net.n_units for net in self.critic.nets().values())

    # ----------------------------------------------------------------- files
    def nets(self) -> dict[str, NGnet]:
        """All networks of the agent by name."""
        return {**self.critic.nets(), **self.actor.nets()}

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The agent as flat arrays: the critic's, the actor's net ("actor/field"), the config."""
        return {**self.critic.state_arrays(), **net_arrays(self.actor.nets()),
                "agent_config": np.array(self.config.to_json()),
                "torque_limit": np.array(self.torque_limit)}

    @classmethod
    def from_state_arrays(cls, arrays: dict[str, np.ndarray]) -> Agent:
        """Inverse of `state_arrays`."""
        config = AgentConfig.from_dict(json.loads(str(arrays["agent_config"])))
        agent = cls(config, float(arrays["torque_limit"]))
        agent.critic.load_state_arrays(arrays)
        load_nets(arrays, agent.actor.nets())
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
