"""Policy evaluation at 0.01 s control: the critic against Monte-Carlo Q of a fixed policy.

The behaviour policy is the pendulum's reference controller (energy pumping, LQR near the
top) plus Gaussian noise of std `BEHAVIOUR_NOISE` N m, each noisy action held for the
variant's `hold` steps; episodes start from the task's default distribution (near upright).
The critic learns from these episodes only, as it would in training (on-line (13) and/or
replay). After
each episode it is compared with Monte-Carlo Q of the same policy:
  - at test pairs (x, u): x from visited states, u ~ U(-umax, umax); Q_MC(x, u) = the mean
    discounted return of `MC_ROLLOUTS` rollouts that hold u, then follow the policy;
  - at test states, the slope in u: Q(x, +umax/2) - Q(x, -umax/2), against the Monte-Carlo
    difference (common random numbers): the fraction of states with the right sign, the same
    over the states whose Monte-Carlo difference is resolved (larger than twice its standard
    error; at the others the sign is the Monte-Carlo noise's), and the ratio of mean sizes.
For the V + model form, `decompose_slope` tells which of its parts sets the slope's sign: the
same slope with the true outcome of holding u in place of the learned model, and with
Monte-Carlo V of the policy in place of the learned V.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import suite
from emrl.config import AgentConfig
from emrl.critics import Critic, make_critic
from emrl.presets import preset, with_overrides
from emrl.run import run_episode
from suite import controllers, rollout

BEHAVIOUR_NOISE = 4.0  # N m: enough to topple the pendulum now and then, so tests see swings
MC_ROLLOUTS = 16
HORIZON_SECONDS = 5.0  # Monte-Carlo returns are truncated here (gamma^500 = 0.007)
MAX_ROLLOUTS = 1024  # rollouts at once, an MjData of ~1.8 MB each (--decompose: 1280 x 16)

_Q_FORM = dict(critic="q", online_critic="true")  # the paper's (13), learned at every step
VARIANTS = {  # overrides of the pendulum's emrl preset, as `emrl train --set` takes them
    "faithful (13)": dict(hold="1", trace_lambda="0", replay_sweeps="0", periodic_inputs="false",
                          **_Q_FORM),
    "paper (13)": dict(hold="1", trace_lambda="0", replay_sweeps="0", periodic_inputs="false",
                       **{"critic_net.max_discount": "1.0", "delete_count": "0.5"}, **_Q_FORM),
    "traces": dict(hold="1", trace_lambda="0.8", replay_sweeps="1", **_Q_FORM),
    "replay": dict(hold="1", trace_lambda="0", replay_sweeps="3", **_Q_FORM),
    "hold 10": dict(hold="10", trace_lambda="0", replay_sweeps="0", **_Q_FORM),
    "hold+traces+replay": dict(hold="10", trace_lambda="0.95", replay_sweeps="3", **_Q_FORM),
    "V+model (default)": dict(),
}


def variant_config(overrides: dict[str, str]) -> AgentConfig:
    """The pendulum's emrl preset with a variant's overrides."""
    return with_overrides(preset("pendulum", "swingup"), overrides)


class BehaviourLearner:
    """The reference controller plus noise acting, a critic learning: what run_episode needs."""

    def __init__(self, config: AgentConfig, env):
        self.config = config
        self.reference = controllers.reference_policy(env)
        self.critic = make_critic(config, env.physics.torque_limit())
        self.umax = env.physics.torque_limit()

    def omega(self, states: np.ndarray) -> np.ndarray:
        """The policy's deterministic part, for the bootstrap of (13)."""
        return self.reference.batch(np.atleast_2d(states))[:, 0]

    def act(self, state: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
        """The noisy behaviour action (its log density is not used here)."""
        u = self.omega(state)[0] + BEHAVIOUR_NOISE * rng.standard_normal()
        return float(np.clip(u, -self.umax, self.umax)), 0.0

    def critic_step(self, state, action, reward, discount, next_state) -> None:
        """On-line critic learning toward (13)."""
        self.critic.step(state, action, reward, discount, next_state, self.omega)


def monte_carlo_returns(env, reference, states: np.ndarray, actions: np.ndarray | None,
                        hold: int, gamma: float, seed: int) -> np.ndarray:
    """Discounted returns (n, MC_ROLLOUTS) of rollouts holding `actions` for `hold` steps,
    then the policy; `actions` None: the policy from the start (returns of V, not Q). Rollout
    r of every state uses the same noise (common random numbers). At most MAX_ROLLOUTS
    rollouts run at once (each holds a MuJoCo MjData).
    """
    steps = int(round(HORIZON_SECONDS / env.control_timestep()))
    noise = np.random.default_rng(seed).standard_normal((MC_ROLLOUTS, steps))
    chunk = max(1, MAX_ROLLOUTS // MC_ROLLOUTS)
    return np.concatenate([
        _returns_from(env, reference, states[start:start + chunk],
                      None if actions is None else actions[start:start + chunk], hold, gamma,
                      noise)
        for start in range(0, states.shape[0], chunk)])


def _returns_from(env, reference, states: np.ndarray, actions: np.ndarray | None, hold: int,
                  gamma: float, noise: np.ndarray) -> np.ndarray:
    """`monte_carlo_returns` of one batch of states, with the rollouts' noise (R, steps)."""
    umax = env.physics.torque_limit()
    steps = noise.shape[1]
    n = states.shape[0]
    qpos0 = np.repeat(states[:, :1], MC_ROLLOUTS, axis=0)
    qvel0 = np.repeat(states[:, 1:], MC_ROLLOUTS, axis=0)
    noise_rows = np.tile(noise, (n, 1))
    clock = {"step": 0}
    if actions is not None:
        clock["u"] = np.repeat(actions, MC_ROLLOUTS)[:, None]

    def policy(observations):
        step = clock["step"]
        clock["step"] += 1
        if step % hold == 0 and (step > 0 or actions is None):  # a new noisy action, held
            u = reference.batch(observations)[:, 0] + BEHAVIOUR_NOISE * noise_rows[:, step]
            clock["u"] = np.clip(u, -umax, umax)[:, None]
        return clock["u"]

    out = rollout.batch_rollout(env, policy, qpos0, qvel0, steps)
    discounts = gamma ** np.arange(steps)
    return (out["rewards"] @ discounts).reshape(n, MC_ROLLOUTS)


def monte_carlo_q(env, reference, states: np.ndarray, actions: np.ndarray, hold: int,
                  gamma: float, seed: int) -> np.ndarray:
    """Mean discounted return of `monte_carlo_returns`, (n,)."""
    return monte_carlo_returns(env, reference, states, actions, hold, gamma, seed).mean(axis=1)


@dataclasses.dataclass
class TestSet:
    """Fixed test pairs and states with their Monte-Carlo values, for one `hold`."""

    pair_states: np.ndarray
    pair_actions: np.ndarray
    pair_q: np.ndarray
    slope_states: np.ndarray
    slope_difference: np.ndarray  # Q_MC(x, +a) - Q_MC(x, -a)
    slope_stderr: np.ndarray  # its standard error over the paired rollouts


def make_test_set(config: AgentConfig, n_pairs: int, n_states: int, seed: int) -> TestSet:
    """Visited states from behaviour episodes, random actions, and their Monte-Carlo Q."""
    rng = np.random.default_rng(seed)
    env = suite.load(config.domain, config.task,
                     task_kwargs={"random": np.random.RandomState(seed)})
    learner = BehaviourLearner(dataclasses.replace(config, online_critic=False), env)
    episodes = []  # 4 behaviour episodes, or as many as hold the states asked for
    while len(episodes) < 4 or sum(map(len, episodes)) < n_pairs + n_states:
        episodes.append(np.array(run_episode(env, learner, rng).states))
    visited = np.concatenate(episodes)
    picks = rng.choice(visited.shape[0], n_pairs + n_states, replace=False)
    pair_states, slope_states = visited[picks[:n_pairs]], visited[picks[n_pairs:]]
    umax = env.physics.torque_limit()
    pair_actions = rng.uniform(-umax, umax, n_pairs)
    reference, hold, gamma = learner.reference, config.hold, config.gamma
    pair_q = monte_carlo_q(env, reference, pair_states, pair_actions, hold, gamma, seed + 1)
    both = np.concatenate([slope_states, slope_states])
    actions = np.concatenate([np.full(n_states, umax / 2), np.full(n_states, -umax / 2)])
    returns = monte_carlo_returns(env, reference, both, actions, hold, gamma, seed + 2)
    paired = returns[:n_states] - returns[n_states:]
    return TestSet(pair_states, pair_actions, pair_q, slope_states, paired.mean(axis=1),
                   paired.std(axis=1, ddof=1) / np.sqrt(MC_ROLLOUTS))


def pooled(test_sets: list[TestSet]) -> TestSet:
    """One test set holding the pairs and states of several (drawn with different seeds)."""
    return TestSet(*(np.concatenate([getattr(tests, field.name) for tests in test_sets])
                     for field in dataclasses.fields(TestSet)))


def score(critic: Critic, tests: TestSet, umax: float) -> dict[str, float]:
    """Correlation and RMSE against Q_MC, and the slope's sign and size against Monte Carlo."""
    q = critic.q(tests.pair_states, tests.pair_actions)
    correlation = float(np.corrcoef(q, tests.pair_q)[0, 1]) if np.std(q) > 0 else 0.0
    n = tests.slope_states.shape[0]
    both = np.concatenate([tests.slope_states, tests.slope_states])
    actions = np.concatenate([np.full(n, umax / 2), np.full(n, -umax / 2)])
    predicted = critic.q(both, actions)
    difference = predicted[:n] - predicted[n:]
    right = np.sign(difference) == np.sign(tests.slope_difference)
    resolved = np.abs(tests.slope_difference) > 2 * tests.slope_stderr
    return {"correlation": correlation,
            "rmse": float(np.sqrt(np.mean((q - tests.pair_q) ** 2))),
            "slope_sign": float(np.mean(right)),
            "slope_sign_resolved": float(np.mean(right[resolved])) if resolved.any() else 0.0,
            "slope_ratio": float(np.mean(np.abs(difference))
                                 / np.mean(np.abs(tests.slope_difference)))}


def held_outcome(env, states: np.ndarray, actions: np.ndarray, hold: int,
                 gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """The true discounted reward (T,) and next state (T, S) of holding u from x."""
    out = rollout.batch_rollout(env, lambda observations: actions[:, None], states[:, :1],
                                states[:, 1:], hold)
    next_states = rollout.observation_vector(out["qpos"][:, -1], out["qvel"][:, -1])
    return out["rewards"] @ gamma ** np.arange(hold), next_states


def decomposable(config: AgentConfig) -> bool:
    """Whether `config` is the V + model form that `decompose_slope` needs."""
    return config.critic == "v_model"


def decompose_slope(critic: Critic, tests: TestSet, env, reference, seed: int
                    ) -> dict[str, float]:
    """The V + model form's slope sign at the resolved test states with one part made true:
    "true_model": the true outcome of holding u, then the learned V; "mc_value": the learned
    model, then Monte-Carlo V of the policy; "true_both": both (a check of the protocol: it
    is Monte-Carlo Q up to the noise of two estimates)."""
    config, umax = critic.config, env.physics.torque_limit()
    n = tests.slope_states.shape[0]
    both = np.concatenate([tests.slope_states, tests.slope_states])
    actions = np.concatenate([np.full(n, umax / 2), np.full(n, -umax / 2)])
    step_discount = config.gamma ** config.hold
    true_reward, true_next = held_outcome(env, both, actions, config.hold, config.gamma)
    model_reward, model_next = critic.predict_outcome(both, actions)

    def mc_value(states):
        return monte_carlo_returns(env, reference, states, None, config.hold, config.gamma,
                                   seed).mean(axis=1)

    forms = {"true_model": true_reward + step_discount * critic.value(true_next),
             "mc_value": model_reward + step_discount * mc_value(model_next),
             "true_both": true_reward + step_discount * mc_value(true_next)}
    resolved = np.abs(tests.slope_difference) > 2 * tests.slope_stderr
    right = {name: np.sign(q[:n] - q[n:]) == np.sign(tests.slope_difference)
             for name, q in forms.items()}
    return {f"sign_{name}": float(np.mean(r[resolved])) if resolved.any() else 0.0
            for name, r in right.items()}


def evaluate_variant(config: AgentConfig, episodes: int, n_pairs: int = 40, n_states: int = 40,
                     seed: int = 0, tests: TestSet | None = None,
                     decompose: tuple[int, ...] = (),
                     same_episodes: bool = False) -> list[dict[str, float]]:
    """Trains a critic under the behaviour policy; the scores after each episode, with
    `decompose_slope`'s after the episodes in `decompose` (V + model form only).

    The behaviour's noise and the critic's replay draw from one generator, so variants that
    replay differently see different episodes; with `same_episodes` they draw from two (seeded
    from `seed`), and every variant of the same `hold` learns from the same episodes.
    """
    if decompose and not decomposable(config):
        raise ValueError("the slope decomposition needs the V + model form")
    tests = tests or make_test_set(config, n_pairs, n_states, seed + 1000)
    rng = np.random.default_rng(seed)
    behaviour_rng = np.random.default_rng([seed, 1]) if same_episodes else rng
    env = suite.load("pendulum", "swingup", task_kwargs={"random": np.random.RandomState(seed)})
    learner = BehaviourLearner(config, env)
    scores = []
    for _ in range(episodes):
        episode = run_episode(env, learner, behaviour_rng)
        learner.critic.replay([episode.arrays()], learner.omega, rng)
        scores.append(score(learner.critic, tests, learner.umax))
        if len(scores) in decompose:
            scores[-1].update(decompose_slope(learner.critic, tests, env, learner.reference,
                                              seed + 2000))
    return scores

