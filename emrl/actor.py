"""Actors: the stochastic soft-max NGnet (Sec. III-C) and the previous Q-gradient method."""

from __future__ import annotations

import numpy as np

from emrl.config import AgentConfig
from emrl.critics import Critic, action_gradient, q_grid, quadrature_grid, softmax_policy
from emrl.features import StateFeatures
from emrl.ngnet import NGnet
from emrl.ngnet.model import heaviest

CANDIDATES = 6  # "critic": the units of largest N_i(x) whose outputs compete


class _NGnetActor:
    """Shared parts: an NGnet on scaled states giving the torque, started as one wide unit."""

    def __init__(self, config: AgentConfig, torque_limit: float):
        self.config = config
        self.features = StateFeatures(config.state_scale, config.periodic_inputs)
        self.torque_limit = float(torque_limit)
        self.net = NGnet(self.features.dim, 1, config.ngnet("actor_net"))
        variance = config.initial_exploration**2
        if config.actor_grid:  # units tiling the state box |x_k| <= state_scale_k
            for centre in self.features.grid(config.actor_grid):
                self.net.add_unit(centre, [0.0], variance=variance)
        else:
            self.net.add_unit(self.features(np.zeros(self.features.scale.size))[0], [0.0],
                              variance=variance)

    def _inputs(self, states: np.ndarray) -> np.ndarray:
        return self.features(states)

    def deterministic(self, states: np.ndarray) -> np.ndarray:
        """Omega(x) from the actor alone, within the torque limit, (T,): the expected output
        E[u | x] (III-D 1-3) ("critic" is the agent's: it needs Q)."""
        limit = self.torque_limit
        return np.clip(self.net.predict(self._inputs(states))[:, 0], -limit, limit)

    def candidates(self, states: np.ndarray, count: int = CANDIDATES) -> np.ndarray:
        """The outputs u_k of the `count` units of largest N_i(x), within the torque limit,
        heaviest first, (T, K)."""
        weights, outputs = self.net.components(self._inputs(states))
        units = heaviest(weights, count)
        means = np.take_along_axis(outputs[:, :, 0], units, axis=1)
        return np.clip(means, -self.torque_limit, self.torque_limit)

    def nets(self) -> dict[str, NGnet]:
        """The actor's network by name, for saving."""
        return {"actor": self.net}

    def target_policy(self, states: np.ndarray, critic: Critic) -> tuple[np.ndarray, ...]:
        """The soft-max (14) of the critic on the quadrature grid of u: the grid (J,) and
        pi(u_j|x) normalised per state, (T, J). The soft-max actor's target; for the gradient
        actor, what its critic would give one."""
        cfg = self.config
        grid = quadrature_grid(self.torque_limit, cfg.quadrature_points)
        return grid, softmax_policy(q_grid(critic, states, grid), cfg.temperature)


class SoftmaxActor(_NGnetActor):
    """Stochastic NGnet actor fitted to the soft-max policy pi(u|x) ~ exp(Q(x, u)/T) (14)."""

    def act(self, state: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
        """A unit i ~ P(i|x), then u ~ P(u|x, i) (III-D 1-1); returns (clipped u, log P(u|x))."""
        u, log_density = self.net.sample_with_log_density(self._inputs(state), rng)
        u = float(u[0, 0])
        return min(max(u, -self.torque_limit), self.torque_limit), float(log_density[0])

    def learn(self, states: np.ndarray, actions: np.ndarray, behaviour_log_density: np.ndarray,
              critic: Critic, rng: np.random.Generator,
              count: float = 1.0) -> dict[str, float]:
        """Fits the actor to the soft-max policy at `states`, each state counting as `count`
        samples (a subsample standing for a larger set); returns weight diagnostics.

        `actor_update` "online": the modified on-line EM (22), one shuffled step-wise pass;
        "batch": `actor_iterations` of weighted batch EM over the same samples, from the
        current units (a unit is produced first at each state far from all units), each unit
        anchored by `actor_anchor` pseudo-samples of its old parameters, keeping the fraction
        `actor_memory` of their sums from before.

        `actor_fit` "importance": the E-step weight (20b), h = P(i|x,u) exp(Q(x,u)/T) /
        P(u|x,theta_0), in the log domain, clipped at `max_log_weight` above its mean and scaled
        to mean 1.
        "quadrature": the expectation over u of (18) by quadrature at each visited state:
        samples (x, u_j) on a grid of u with weights pi(u_j|x), normalised per state.
        """
        cfg = self.config
        inputs = self._inputs(states)
        if cfg.actor_fit == "importance":
            log_w = critic.q(states, actions) / cfg.temperature - behaviour_log_density  # (20b)
            log_w = np.minimum(log_w - log_w.mean(), cfg.max_log_weight)
            weights = np.exp(log_w - log_w.max())
            weights *= weights.size / weights.sum()
            xs, us = inputs, np.asarray(actions, dtype=float).reshape(-1, 1)
            means = us
        else:
            grid, pi = self.target_policy(states, critic)
            weights = pi.reshape(-1)
            means = (pi @ grid)[:, None]
        effective = weights.sum() ** 2 / (weights**2).sum() / weights.size
        if count != 1.0:
            weights = weights * count
        if cfg.actor_update == "batch":  # (18) by batch EM, the E-step weighted as in (22)
            self.net.produce(inputs, means)
            if cfg.actor_fit == "importance":
                self.net.fit(xs, us, n_iter=cfg.actor_iterations, tol=0.0, weight=weights,
                             anchor=cfg.actor_anchor, memory=cfg.actor_memory)
            else:
                self.net.fit_grid(inputs, grid, weights.reshape(pi.shape),
                                  n_iter=cfg.actor_iterations, tol=0.0,
                                  anchor=cfg.actor_anchor, memory=cfg.actor_memory)
            return {"actor_weight_ess": float(effective)}
        if cfg.actor_fit == "quadrature":  # the samples (x, u_j), state by state
            xs = np.repeat(inputs, grid.size, axis=0)
            us = np.tile(grid, inputs.shape[0])[:, None]
        order = rng.permutation(weights.size)
        self.net.partial_fit(xs[order], us[order], weight=weights[order])  # (22)
        return {"actor_weight_ess": float(effective)}


class GradientActor(_NGnetActor):
    """The previous method: a deterministic NGnet trained toward u + step * dQ/du."""

    def act(self, state: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
        """Omega(x) plus Gaussian exploration noise, clipped; returns (u, log density)."""
        mean = float(self.deterministic(state)[0])
        noise = self.config.gradient_noise
        u = mean + noise * rng.standard_normal()
        log_density = -0.5 * ((u - mean) / noise) ** 2 - np.log(noise * np.sqrt(2 * np.pi))
        return float(np.clip(u, -self.torque_limit, self.torque_limit)), float(log_density)

    def learn(self, states: np.ndarray, actions: np.ndarray, behaviour_log_density: np.ndarray,
              critic: Critic, rng: np.random.Generator,
              count: float = 1.0) -> dict[str, float]:
        """The NGnet toward the Q-ascent targets at the saved states, each counting as `count`
        samples: one shuffled step-wise pass of on-line EM, or with `actor_update` "batch"
        `actor_iterations` of batch EM from the current units (anchored and with memory as the
        soft-max actor's batch fit)."""
        cfg = self.config
        current = self.deterministic(states)
        targets = current + cfg.gradient_step * action_gradient(critic, states, current,
                                                                self.torque_limit)
        targets = np.clip(targets, -self.torque_limit, self.torque_limit)[:, None]
        inputs = self._inputs(states)
        if cfg.actor_update == "batch":
            self.net.produce(inputs, targets)
            self.net.fit(inputs, targets, n_iter=cfg.actor_iterations, tol=0.0, weight=count,
                         anchor=cfg.actor_anchor, memory=cfg.actor_memory)
            return {"actor_weight_ess": 1.0}
        order = rng.permutation(targets.shape[0])
        self.net.partial_fit(inputs[order], targets[order], weight=count)
        return {"actor_weight_ess": 1.0}


def make_actor(config: AgentConfig, torque_limit: float) -> SoftmaxActor | GradientActor:
    """The actor the config names."""
    return (SoftmaxActor if config.actor == "softmax" else GradientActor)(config, torque_limit)
