"""What the critic kinds share: the transition buffer, the episode's steps, lambda-returns,
the nets' scaled inputs, and saving nets."""

from __future__ import annotations

import numpy as np

import suite
from emrl.config import AgentConfig
from emrl.features import StateFeatures
from emrl.ngnet import NGnet


class TransitionBuffer:
    """The last `size` decision transitions (x, u, R, gamma^k, x') of all episodes."""

    def __init__(self, state_dim: int, size: int):
        self.state_dim, self.size = state_dim, size
        self.data = np.zeros((0, 2 * state_dim + 3))

    def extend(self, steps: dict[str, np.ndarray]) -> None:
        """An episode's decision transitions (`joined_steps`) join; the oldest beyond `size`
        leave."""
        transition = np.concatenate([steps["states"], steps["actions"][:, None],
                                     steps["rewards"][:, None], steps["discounts"][:, None],
                                     steps["next_states"]], axis=1)
        self.data = np.concatenate([self.data, transition])[-self.size:]

    def columns(self) -> tuple[np.ndarray, ...]:
        """States (N, S), actions, rewards, discounts (N,) and next states (N, S)."""
        s, data = self.state_dim, self.data
        return data[:, :s], data[:, s], data[:, s + 1], data[:, s + 2], data[:, s + 3:]

    def states(self, last: int) -> np.ndarray:
        """The states x of the last `last` transitions, (<= last, S)."""
        return self.data[-last:, :self.state_dim]


class NetInputs:
    """The NGnets' inputs: states scaled (periodic in the angles with `periodic_inputs`,
    emrl/features.py), u divided by the torque limit; and the task's fall rule."""

    def __init__(self, config: AgentConfig, torque_limit: float):
        self.features = StateFeatures(config.state_scale, config.periodic_inputs)
        self.state_scale = np.asarray(config.state_scale, dtype=float)
        self.torque_limit = float(torque_limit)
        self.fall_angle = config.fall_angle
        self._fallen = suite.fall_rule(config.domain)

    def __call__(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The (x, u) inputs of a batch, (T, dim + 1)."""
        inputs = self.features(states)
        actions = np.asarray(actions, dtype=float).reshape(inputs.shape[0], 1)
        return np.concatenate([inputs, actions / self.torque_limit], axis=1)

    def fallen(self, states: np.ndarray):
        """The task's fall rule at `fall_angle` (never if it is 0)."""
        return self._fallen(states, self.fall_angle)

    def state_widths(self, init_width) -> tuple[float, ...]:
        """The new-unit widths `init_width` of an (x, u) net over its state inputs (all but u)."""
        widths = np.broadcast_to(np.asarray(init_width, float), (self.features.dim + 1,))
        return tuple(float(w) for w in widths[:-1])


class NGnetCritic:
    """What the NGnet critic kinds share: their config, inputs, buffer and episode count, the
    start of their replay, and their files. A kind adds its nets (`nets`), `q`, `step` and
    the rest of `replay`."""

    ready = True  # Q is there from the start (0 while a net has no units)

    def __init__(self, config: AgentConfig, torque_limit: float):
        self.config = config
        self.inputs = NetInputs(config, torque_limit)
        self.buffer = TransitionBuffer(len(config.state_scale), config.buffer_size)
        self.episodes = 0  # episodes replayed so far (`late_ridge`)

    def nets(self) -> dict[str, NGnet]:
        """The critic's nets by name, critic_net's first."""
        raise NotImplementedError

    def _begin_replay(self, episodes: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        """Counts the episode, lowers critic_net's ridge when due, adds the episode's
        transitions (with `mirror`, and their reflections) to the buffer; returns its steps
        (`joined_steps`)."""
        self.episodes += 1
        lower_ridge(next(iter(self.nets().values())), self.config, self.episodes)
        if self.config.mirror:
            episodes = episodes + [mirrored(episode) for episode in episodes]
        steps = joined_steps(episodes, self.config)
        self.buffer.extend(steps)
        return steps

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The nets, the buffer and the episode count, for agent.npz."""
        return {**net_arrays(self.nets()), "critic_buffer": self.buffer.data,
                "critic_episodes": np.array(self.episodes)}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Inverse of `state_arrays`."""
        load_nets(arrays, self.nets())
        self.buffer.data = np.array(arrays["critic_buffer"], dtype=float)
        self.episodes = int(arrays["critic_episodes"])


def predict(net: NGnet, inputs: np.ndarray) -> np.ndarray:
    """A one-output net's prediction (T,); 0 while it has no units."""
    return net.predict(inputs)[:, 0] if net.n_units else np.zeros(inputs.shape[0])


def lower_ridge(net: NGnet, config: AgentConfig, episodes: int) -> None:
    """critic_net's ridge becomes `late_ridge` once `late_ridge_episode` episodes are past."""
    if (config.late_ridge and episodes > config.late_ridge_episode
            and net.config.ridge != config.late_ridge):
        net.set_ridge(config.late_ridge)


def net_arrays(nets: dict[str, NGnet]) -> dict[str, np.ndarray]:
    """The nets' states as flat arrays, keys "name/field"."""
    return {f"{name}/{key}": value for name, net in nets.items()
            for key, value in net.state_dict().items()}


def load_nets(arrays: dict[str, np.ndarray], nets: dict[str, NGnet]) -> None:
    """Puts into each of `nets` its state saved by `net_arrays` under its name."""
    for name, net in nets.items():
        prefix = f"{name}/"
        net.load_state_dict({key[len(prefix):]: value for key, value in arrays.items()
                             if key.startswith(prefix)})


def mirrored(episode: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A trajectory reflected through the upright, states and actions negated: the pendulum's
    and the acrobot's dynamics and rewards are symmetric under (x, u) -> (-x, -u)."""
    return dict(episode, states=-episode["states"], step_states=-episode["step_states"],
                actions=-episode["actions"])


def joined_steps(episodes: list[dict[str, np.ndarray]],
                 config: AgentConfig) -> dict[str, np.ndarray]:
    """An episode's trajectories (one per start) as transitions, joined: at decision steps
    states, actions, rewards, discounts, next_states and `cut` (True at the last step of a
    trajectory that another follows: a lambda-return stops there); at control steps the same
    with "fine_" (the action held; the discount 0 after a fall)."""
    parts: dict[str, list] = {key: [] for key in (
        "states", "actions", "rewards", "discounts", "next_states", "cut", "fine_states",
        "fine_actions", "fine_rewards", "fine_discounts", "fine_next_states", "fine_cut")}
    for number, data in enumerate(episodes):
        fine = data["step_states"]
        fine_steps = fine.shape[0] - 1  # only a trajectory's last hold can be cut short
        fine_discounts = np.full(fine_steps, config.gamma)
        fine_discounts[-1] *= not data["terminal"]  # nothing follows a fall
        following = number < len(episodes) - 1
        arrays = {"states": data["states"][:-1], "actions": data["actions"],
                  "rewards": data["rewards"], "discounts": data["discounts"],
                  "next_states": data["states"][1:],
                  "cut": _last_marked(data["actions"].size, following),
                  "fine_states": fine[:-1],
                  "fine_actions": np.repeat(data["actions"], config.hold)[:fine_steps],
                  "fine_rewards": data["step_rewards"], "fine_discounts": fine_discounts,
                  "fine_next_states": fine[1:],
                  "fine_cut": _last_marked(fine_steps, following)}
        for key, value in arrays.items():
            parts[key].append(value)
    return {key: np.concatenate(value) for key, value in parts.items()}


def _last_marked(size: int, mark: bool) -> np.ndarray:
    """A bool array of `size`, its last element `mark`, the others False."""
    marked = np.zeros(size, bool)
    marked[-1] = mark
    return marked


def lambda_returns(rewards: np.ndarray, bootstrap: np.ndarray, discount: np.ndarray,
                   trace_lambda) -> np.ndarray:
    """lambda-returns G_j = R_j + g_j ((1 - lambda) b_j + lambda G_{j+1}), G past the end = b.

    `rewards` R_j and `discount` g_j (gamma^steps) per decision step, `bootstrap` b_j the
    critic's value of x_{j+1}. lambda = 0 gives the one-step targets (13); lambda = 1 the
    discounted returns, bootstrapped at the episode's end. `trace_lambda` may be an array
    (per step j): 0 at j cuts the return there (b_j alone follows R_j).
    """
    # The recursion on Python floats: the same double arithmetic as on NumPy's scalars,
    # without their cost a call.
    rewards = np.asarray(rewards, dtype=float)
    values, discounts = (np.asarray(a, dtype=float).tolist() for a in (bootstrap, discount))
    lambdas = np.broadcast_to(trace_lambda, rewards.shape).tolist()
    returns = rewards.tolist()
    following = values[-1]
    for j in range(len(returns) - 1, -1, -1):
        following = returns[j] + discounts[j] * ((1 - lambdas[j]) * values[j]
                                                 + lambdas[j] * following)
        returns[j] = following
    return np.array(returns)
