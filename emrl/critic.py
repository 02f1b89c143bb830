"""The critic (Sec. III-B): NGnets approximating Q(x, u), trained on-line and by replay.

Three forms, chosen by `AgentConfig.advantage_critic` and `AgentConfig.advantage_model`:
- Q form [paper]: one NGnet on (x, u) trained toward (13), r + gamma Q(x', Omega(x')), on-line
  at each decision step, and toward lambda-returns over the saved episode in replay.
- V + A form [here]: Q(x, u) = V(x) + A(x, u). V, an NGnet on x, learns the behaviour's state
  value (TD(0) on-line, lambda-returns in replay). A, an NGnet on (x, u), learns the one-step
  advantage R + gamma^k V(x') - V(x): over a held action the plant is deterministic, so this
  target has no return noise and its slope in u is V's slope along the dynamics (the advantage
  view of Tallec, Blier & Ollivier 2019, "Making deep Q-learning methods robust to time
  discretization"; Baird 1994).
- V + model form [here]: the same V, and instead of an A net, an NGnet model of the held
  action's outcome, (x, u) -> (x' - x, R), learned by on-line EM from the same transitions:
  Q(x, u) = R^(x, u) + gamma^k V(x^'(x, u)). A smooth, deterministic map is far easier for
  an NGnet than the advantage, whose slope in u is a small difference of values; the slope of
  this Q in u is V's gradient along the learned dynamics (Doya 2000, "Reinforcement learning
  in continuous time and space", whose value-gradient policy uses a learned NGnet model too).
A fourth form, without NGnets, is the acrobot's: emrl/value_gradient.py, a subclass.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from emrl.config import AgentConfig
from emrl.features import StateFeatures
from emrl.ngnet import NGnet, NGnetConfig
from suite.common import wrap_angle

Policy = Callable[[np.ndarray], np.ndarray]  # states (T, S) -> actions (T,)


class Critic:
    """Q(x, u) as one NGnet on (x, u), or V(x) + A(x, u) as two (`advantage_critic`).

    Inputs are scaled: x by `state_scale` (periodic in the angles with `periodic_inputs`, see
    emrl/features.py), u by the torque limit, so that the NGnet's unit widths are in
    comparable units.
    """

    def __init__(self, config: AgentConfig, torque_limit: float):
        """A critic with no units; the first update produces them."""
        self.config = config
        self.state_scale = np.asarray(config.state_scale, dtype=float)
        self.features = StateFeatures(config.state_scale, config.periodic_inputs)
        self.torque_limit = float(torque_limit)
        state_dim = self.state_scale.size
        self.q_net, self.v_net, self.model_net = self._networks()
        self.policy: Policy | None = None  # Omega, for the model's lookahead (model_depth)
        # The last `advantage_buffer` decision transitions (x, u, R, gamma^k, x') of all
        # episodes: replayed by the A net or the model; their states are the actor's data.
        self.buffer = np.zeros((0, 2 * state_dim + 3))
        # With `model_step`, the last advantage_buffer x hold control steps (x, u, r, x'):
        # the step model's data.
        self.step_buffer = np.zeros((0, 2 * state_dim + 2))
        self.episodes = 0  # episodes replayed so far (`late_ridge`)

    def _networks(self) -> tuple[NGnet | None, NGnet | None, NGnet | None]:
        """Q (or A in the V + A form), V and the model, None where the form has none."""
        config, input_dim = self.config, self.features.dim
        q_net = model_net = v_net = None
        if config.advantage_model:
            model_config = config.model_net
            if config.model_action_width:  # the state's widths, then u's
                model_config = dataclasses.replace(model_config, init_width=self._state_widths(
                    model_config) + (float(config.model_action_width),))
            model_net = NGnet(input_dim + 1, self.state_scale.size + 1, model_config)
        else:
            q_net = NGnet(input_dim + 1, 1, config.critic_net)
        if config.advantage_critic:  # V(x) takes the state part of the critic's unit widths
            v_config = dataclasses.replace(config.critic_net,
                                           init_width=self._state_widths(config.critic_net))
            v_net = NGnet(input_dim, 1, v_config)
        return q_net, v_net, model_net

    def _state_widths(self, net_config: NGnetConfig) -> tuple[float, ...]:
        """The new-unit widths of an (x, u) net's config over its state inputs (all but u)."""
        widths = np.broadcast_to(np.asarray(net_config.init_width, float),
                                 (self.features.dim + 1,))
        return tuple(float(w) for w in widths[:-1])

    @property
    def has_value(self) -> bool:
        """Whether the form has a V(x) of its own (`value`)."""
        return self.v_net is not None

    ready = True  # whether Q is there for the actor to learn from (see ValueGradientCritic)

    # ----------------------------------------------------------------- evaluation
    def _inputs(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        inputs = self.features(states)
        actions = np.asarray(actions, dtype=float).reshape(inputs.shape[0], 1)
        return np.concatenate([inputs, actions / self.torque_limit], axis=1)

    @staticmethod
    def _predict(net: NGnet, inputs: np.ndarray) -> np.ndarray:
        return net.predict(inputs)[:, 0] if net.n_units else np.zeros(inputs.shape[0])

    def value(self, states: np.ndarray) -> np.ndarray:
        """V(x) of the V + A form, (T,); 0 at fallen states (terminal, see `fallen`)."""
        value = self._predict(self.v_net, self.features(states))
        if self.config.fall_angle > 0:
            value[fallen(states, self.config)] = 0.0
        return value

    def q(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Q(x, u) for a batch of states (T, S) and actions (T,) or (T, 1) -> (T,)."""
        if self.model_net is not None:
            return self._model_lookahead(states, actions)
        q = self._predict(self.q_net, self._inputs(states, actions))
        return q if self.v_net is None else q + self.value(states)

    def _model_lookahead(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Q of the V + model form: R^ + gamma^k V(x^'); with `model_depth` H > 1, the actor
        Omega (`policy`) acts on the model for H - 1 more holds before V is read (model-based
        value expansion, Feinberg et al. 2018); a fall ends the lookahead (V = 0 beyond)."""
        depth, step_discount = self.config.model_depth, self.config.gamma ** self.config.hold
        if depth > 1 and self.policy is None:
            raise ValueError("model_depth > 1 needs the critic's policy (set by the Agent)")
        total, following = self.predict_outcome(states, actions)
        discount, alive = step_discount, 1.0
        for _ in range(depth - 1):
            alive = alive * ~fallen(following, self.config)
            reward, following = self.predict_outcome(following, self.policy(following))
            total = total + discount * alive * reward
            discount *= step_discount
        return total + discount * alive * self.value(following)

    def predict_outcome(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """The model's discounted reward R (T,) and next state x' (T, S) of holding u from x.

        With `model_step`, the step model composed `hold` times, u held: R = sum_j gamma^j
        r_j; a state predicted fallen ends the sum and is x' (V reads 0 there).
        """
        states = np.atleast_2d(states)
        if not self.model_net.n_units:
            return np.zeros(states.shape[0]), states
        if not self.config.model_step:
            reward, next_states = self._model_step(states, actions)
            return reward * self.config.hold, next_states
        total, alive = np.zeros(states.shape[0]), np.ones(states.shape[0], bool)
        for step in range(self.config.hold):
            reward, following = self._model_step(states, actions)
            total += self.config.gamma ** step * alive * reward
            states = np.where(alive[:, None], following, states)
            alive &= ~fallen(states, self.config)
        return total, states

    def _model_step(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """The model's output at (x, u): its reward output (T,) and next state (T, S)."""
        outputs = self.model_net.predict(self._inputs(states, actions))
        next_states = states + outputs[:, :-1] * self.state_scale
        angles = self.features.angles  # observations: angles, then velocities
        next_states[:, :angles] = wrap_angle(next_states[:, :angles])
        return outputs[:, -1], next_states

    def _outcome_targets(self, states, next_states, rewards, steps: int) -> np.ndarray:
        """Model targets ((x' - x) / scale, angles wrapped, and R / steps), (T, S + 1)."""
        change = np.atleast_2d(next_states) - np.atleast_2d(states)
        angles = self.features.angles
        change[:, :angles] = wrap_angle(change[:, :angles])
        return np.concatenate([change / self.state_scale,
                               np.reshape(rewards, (-1, 1)) / steps], axis=1)

    def buffer_states(self, last: int) -> np.ndarray:
        """The states x of the buffer's last `last` decision transitions, (<= last, S)."""
        return self.buffer[-last:, :self.state_scale.size]

    def q_grid(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Q at every pair of states (T, S) and action values (J,) -> (T, J)."""
        states = np.atleast_2d(states)
        rows, points = states.shape[0], actions.size
        tiled = np.repeat(states, points, axis=0)
        return self.q(tiled, np.tile(actions, rows)).reshape(rows, points)

    def action_gradient(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """dQ/du by central differences, (T,)."""
        step = 0.05 * self.torque_limit
        actions = np.asarray(actions, dtype=float).reshape(-1)
        return (self.q(states, actions + step) - self.q(states, actions - step)) / (2 * step)

    # ----------------------------------------------------------------- learning
    def _bootstrap(self, next_states: np.ndarray, omega: Policy) -> np.ndarray:
        """Q(x', Omega(x')) for the Q form, V(x') for the V + A form."""
        if self.v_net is None:
            return self.q(next_states, omega(next_states))
        return self.value(next_states)

    def _fit(self, states, actions, targets, next_states, rewards, discounts) -> None:
        """On-line EM steps, in order: Q toward `targets`; or V toward them, A to the advantage."""
        inputs = self._inputs(states, actions)
        if self.v_net is None:
            self.q_net.partial_fit(inputs, np.reshape(targets, (-1, 1)),
                                   batch_size=self.config.replay_batch)
            return
        scaled = self.features(states)
        if self.model_net is not None:
            self.v_net.partial_fit(scaled, np.reshape(targets, (-1, 1)))
            if not self.config.model_step:  # the step model learns between episodes only
                self.model_net.partial_fit(inputs, self._outcome_targets(
                    states, next_states, rewards, self.config.hold))
            return
        for row in range(inputs.shape[0]):
            self.v_net.partial_fit(scaled[row], [targets[row]])
            advantage = (rewards[row] + discounts[row] * self.value(next_states[row])[0]
                         - self.value(states[row])[0])
            self.q_net.partial_fit(inputs[row], [advantage])

    def step(self, state, action, reward: float, discount: float, next_state,
             omega: Policy) -> None:
        """On-line learning at one decision step (III-D 1-3): the one-step target (13)."""
        next_state = np.atleast_2d(next_state)
        target = reward + discount * self._bootstrap(next_state, omega)[0]  # (13)
        self._fit(np.atleast_2d(state), [action], [target], next_state, [reward], [discount])

    def replay(self, episodes: list[dict[str, np.ndarray]], omega: Policy,
               rng: np.random.Generator) -> None:
        """Between episodes: the episode's trajectories (one per start, `Episode.arrays`) join
        the buffer, then `replay_sweeps` shuffled passes toward lambda-returns (cut where a
        trajectory ends).

        Q form: Q over the episode's decision steps. V + A form: V over every control step
        of the episode (lambda per step = trace_lambda^(1/hold)); A over a buffer of the last
        `advantage_buffer` decision transitions of all episodes, toward the one-step
        advantage with the current V (valid whichever policy produced the transition).
        V + model form: V as in the V + A form; the model is fitted by `model_iterations`
        batch EM iterations over the buffer, after units are produced for the episode's
        transitions; with `model_iterations=0` it makes `model_sweeps` on-line passes over
        the buffer instead, or as many as cover `model_samples` samples if that is more, in
        mini-batches of `model_batch` (with `model_step`: `model_samples` samples of the step
        buffer, in shuffled passes). Both V forms: then `value_replay` passes of V over
        the buffer's transitions toward R + gamma^k V(x'), or toward lambda-returns with
        `value_replay_lambda` (cut where the buffer's episodes end).
        """
        cfg = self.config
        self.episodes += 1
        net = self.v_net if self.v_net is not None else self.q_net  # critic_net's
        if (cfg.late_ridge and self.episodes > cfg.late_ridge_episode
                and net.config.ridge != cfg.late_ridge):
            net.set_ridge(cfg.late_ridge)
        steps = joined_steps(episodes, cfg)
        self._extend_buffer(steps)
        states, next_states = steps["states"], steps["next_states"]
        if self.v_net is None:
            trace_lambda = np.where(steps["cut"], 0.0, cfg.trace_lambda)
            for _ in range(cfg.replay_sweeps):
                bootstrap = self._bootstrap(next_states, omega)
                targets = lambda_returns(steps["rewards"], bootstrap, steps["discounts"],
                                         trace_lambda)
                order = rng.permutation(targets.size)
                self._fit(states[order], steps["actions"][order], targets[order],
                          next_states[order], steps["rewards"][order],
                          steps["discounts"][order])
            return
        fine_scaled = self.features(steps["fine_states"])
        step_lambda = np.where(steps["fine_cut"], 0.0, cfg.trace_lambda ** (1.0 / cfg.hold))
        s = self.state_scale.size
        b_states, b_actions = self.buffer[:, :s], self.buffer[:, s]
        b_rewards, b_discounts, b_next = self.buffer[:, s + 1], self.buffer[:, s + 2], \
            self.buffer[:, s + 3:]
        inputs = self._inputs(b_states, b_actions)
        model_inputs, outcomes, model_passes = self._model_data(steps, inputs, b_states, b_next,
                                                                b_rewards)
        if self.model_net is not None and cfg.model_iterations:  # batch EM (3)-(5), buffer
            new = max(outcomes.shape[0] - steps["rewards"].size, 0)  # the episode's rows
            self.model_net.produce(model_inputs[new:], outcomes[new:])
            self.model_net.fit(model_inputs, outcomes, n_iter=cfg.model_iterations,
                               width_prior=cfg.model_width_prior)
        for sweep in range(max(cfg.replay_sweeps, model_passes)):
            if sweep < cfg.replay_sweeps:
                targets = lambda_returns(steps["fine_rewards"],
                                         self.value(steps["fine_next_states"]),
                                         steps["fine_discounts"], step_lambda)
                order = rng.permutation(targets.size)
                self.v_net.partial_fit(fine_scaled[order], targets[order, None],
                                       batch_size=cfg.replay_batch)
            if self.model_net is not None:  # the model: a fixed map, its targets fixed too
                if sweep < model_passes:
                    order = self._model_order(outcomes.shape[0], rng)
                    self.model_net.partial_fit(model_inputs[order], outcomes[order],
                                               batch_size=cfg.model_batch)
            elif sweep < cfg.replay_sweeps:
                order = rng.permutation(b_rewards.size)
                advantage = b_rewards + b_discounts * self.value(b_next) - self.value(b_states)
                self.q_net.partial_fit(inputs[order], advantage[order, None],
                                       batch_size=cfg.replay_batch)
        # V over the buffer: one-step targets as (13), or lambda-returns within each episode
        ends = np.append(np.any(b_next[:-1] != b_states[1:], axis=1), True)
        buffer_lambda = np.where(ends, 0.0, cfg.value_replay_lambda)
        for _ in range(cfg.value_replay):
            order = rng.permutation(b_rewards.size)
            targets = (lambda_returns(b_rewards, self.value(b_next), b_discounts, buffer_lambda)
                       if cfg.value_replay_lambda
                       else self._one_step_values(b_states, b_rewards, b_discounts, b_next))
            self.v_net.partial_fit(inputs[order, :-1], targets[order, None],  # x's features
                                   batch_size=cfg.replay_batch)

    def _extend_buffer(self, steps: dict[str, np.ndarray]) -> None:
        """An episode's decision transitions (`joined_steps`) join the buffer, which keeps the
        last `advantage_buffer`."""
        transition = np.concatenate([steps["states"], steps["actions"][:, None],
                                     steps["rewards"][:, None], steps["discounts"][:, None],
                                     steps["next_states"]], axis=1)
        self.buffer = np.concatenate([self.buffer, transition])[-self.config.advantage_buffer:]

    def _one_step_values(self, states, rewards, discounts, next_states) -> np.ndarray:
        """The V targets of the buffer passes (`value_target`): R + gamma^k V(x') of the
        buffered action, or the soft-max mean or the max of the model's Q over the grid of u."""
        cfg = self.config
        if cfg.value_target == "behaviour":
            return rewards + discounts * self.value(next_states)
        q = self.q_grid(states, quadrature_grid(self.torque_limit, cfg.quadrature_points))
        if cfg.value_target == "greedy":
            return q.max(axis=1)
        return (softmax_policy(q, cfg.temperature) * q).sum(axis=1)

    def _model_data(self, steps: dict[str, np.ndarray], inputs, b_states, b_next, b_rewards):
        """The model's inputs and targets, and its on-line passes this episode (none with
        `model_iterations`, the batch fit): the decision buffer's held actions, or
        (`model_step`) the step buffer, after the episode's steps join it."""
        cfg = self.config
        if self.model_net is None:
            return None, None, 0
        if not cfg.model_step:
            passes = 0 if cfg.model_iterations else max(
                cfg.model_sweeps, -(-cfg.model_samples // b_rewards.size))
            return (inputs, self._outcome_targets(b_states, b_next, b_rewards, cfg.hold),
                    passes)
        transition = np.concatenate([steps["fine_states"], steps["fine_actions"][:, None],
                                     steps["fine_rewards"][:, None], steps["fine_next_states"]],
                                    axis=1)
        self.step_buffer = np.concatenate([self.step_buffer, transition])[
            -cfg.advantage_buffer * cfg.hold:]
        s = self.state_scale.size
        b = self.step_buffer
        return (self._inputs(b[:, :s], b[:, s]),
                self._outcome_targets(b[:, :s], b[:, s + 2:], b[:, s + 1], 1), 1)

    def _model_order(self, rows: int, rng: np.random.Generator) -> np.ndarray:
        """The model's samples of one pass: all rows shuffled; with `model_step`,
        `model_samples` of them (shuffled passes over the step buffer, the last cut short)."""
        if not self.config.model_step:
            return rng.permutation(rows)
        passes = -(-self.config.model_samples // rows)
        order = np.concatenate([rng.permutation(rows) for _ in range(passes)])
        return order[:self.config.model_samples]

    # ----------------------------------------------------------------- files
    def nets(self) -> dict[str, NGnet]:
        """The critic's networks by name, for saving."""
        nets = {"critic_q": self.q_net, "critic_v": self.v_net, "critic_model": self.model_net}
        return {name: net for name, net in nets.items() if net is not None}

    @property
    def n_units(self) -> int:
        """Total units of the critic's networks."""
        return sum(net.n_units for net in self.nets().values())

    def state_arrays(self) -> dict[str, np.ndarray]:
        """What the critic holds besides its networks, for agent.npz: its buffers."""
        return {"critic_buffer": self.buffer, "critic_step_buffer": self.step_buffer,
                "critic_episodes": np.array(self.episodes)}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Inverse of `state_arrays`; files from before model_step lack the step buffer, and
        those from before late_ridge the episode count."""
        self.buffer = np.array(arrays["critic_buffer"], dtype=float)
        if "critic_step_buffer" in arrays:
            self.step_buffer = np.array(arrays["critic_step_buffer"], dtype=float)
        if "critic_episodes" in arrays:
            self.episodes = int(arrays["critic_episodes"])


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


def lambda_returns(rewards: np.ndarray, bootstrap: np.ndarray, discount: np.ndarray,
                   trace_lambda: float) -> np.ndarray:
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


def fallen(states: np.ndarray, config: AgentConfig) -> np.ndarray | bool:
    """Whether an observed angle is beyond `config.fall_angle` (never if it is 0).

    States (S,) give a bool, (T, S) an array; angles are the first half of a state.
    """
    if config.fall_angle <= 0:
        return False if np.ndim(states) == 1 else np.zeros(len(states), bool)
    angles = np.atleast_2d(states)[:, :np.size(config.state_scale) // 2]
    beyond = (np.abs(angles) > config.fall_angle).any(axis=1)
    return beyond if np.ndim(states) > 1 else bool(beyond[0])
