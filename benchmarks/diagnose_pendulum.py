"""Why a pendulum run fails: success by initial energy, and the actor with an oracle critic.

    python benchmarks/diagnose_pendulum.py energy RUN_FOLDER [--at ANGLE]
    python benchmarks/diagnose_pendulum.py oracle [--episodes 12] [--seed 0] [--set K=V ...]
                                          [--task acrobot/balance] [--follow lqr]
                                          [--extra-starts N]
    python benchmarks/diagnose_pendulum.py critic [--episodes 30] [--seed 0] [--set K=V ...]
                                          [--task acrobot/balance] [--actor gradient]
    python benchmarks/diagnose_pendulum.py milestones REPRODUCE_FOLDER [REPRODUCE_FOLDER ...]
    python benchmarks/diagnose_pendulum.py fit RUN_FOLDER [--iterations 5]
    python benchmarks/diagnose_pendulum.py replay RUN_FOLDER --at ANGLE
    python benchmarks/diagnose_pendulum.py upright [--episodes 14] [--seed 1] [--set K=V ...]
    python benchmarks/diagnose_pendulum.py holds [--episodes 18] [--seed 0] [--set K=V ...]
                                          [--run RUN_FOLDER ...]
    python benchmarks/diagnose_pendulum.py ridge-scale RUN_FOLDER [RUN_FOLDER ...]
    python benchmarks/diagnose_pendulum.py subsample [--episodes 15] [--seeds 68,69,70,71]
                                          [--states 250] [--set K=V ...]

`energy`: the saved deterministic actor from each of the 31 evaluation starts, sorted by the
start's mechanical energy (0 = at rest upright, -19.6 J = at rest hanging), with its outcome
and its angle and velocity at the end of the 7 s, and the actor's torque at rest hanging.
If the pole comes to rest off the top from hanging still, then at that rest point, each with
its slope in qdot (a torque falling with qdot brakes, so the rest point attracts): the
actor's torque; the soft-max target it is fitted to; V; the same target through the true
dynamics and V (the model's fault or V's?); the target from Monte-Carlo Q of the actor (as
`oracle`'s, 3 s); and the discounted 7 s returns of the deterministic and the exploring
actor (V's is the exploring one's). `--at ANGLE` prints those at rest at that angle whatever
the rollouts do (another run's rest point, say).

`oracle`: the soft-max actor learning as in training, but with the learned critic replaced by
Monte-Carlo Q of the current deterministic actor (hold u for `hold` steps, then follow it for
3 s): separates what the actor can do from what the critic gives it. As in training, the
actor is fitted at the last `actor_replay` decision states of all episodes so far
(`--set actor_replay=0`: the episode's states only, as this diagnosis did before
2026-12-15). `--task acrobot/balance` does the same on the acrobot; with `--follow lqr` there,
the oracle's Q follows the LQR of suite.controllers after the held u instead of the actor (Q of
a policy that balances, near Q*): whether the actor, given that target at its own states,
learns to balance. Each episode also prints its number of decisions (with `fall_angle`, how
soon it fell), and the RMSE of the actor's output to its soft-max mean target at the states
it was fitted at. `--extra-starts N` (acrobot): after each episode, N more 1 s rollouts of the
deterministic actor plus N(0, 1) N m white noise, from fresh starts of the task's
distribution; their states at every `hold`-th step (with `fall_angle`, until the rollout
falls, as a training episode would end) join the states the actor is fitted at (does the
actor balance when it gets more near-upright states than its episodes give?).

`critic`: training as usual; after each episode the deterministic actor is evaluated next to
two policies read off the learned critic at each step, over the actor's quadrature grid of u:
greedy (argmax Q) and the soft-max mean (the expectation the actor's target has): if these
are solved long before the actor, the actor lags; if not, the critic is what is missing.
Each cell: the success fraction of the 30 starts, H if hanging still succeeds, and the
swing-up time from hanging still ("never" if it never stays up). `--task acrobot/balance`
and `--actor gradient` train that task and actor instead (the greedy and soft-max policies
are read off its critic on the quadrature grid and temperature of its config, whatever the
actor); on the acrobot a cell is the success fraction alone. With the value-gradient critic
(the acrobot's) three more columns: whether its DHP field is new after the episode or kept
from before (a fit discarded), the spectral radius of its affine model's closed loop under
the field's soft-max policy fitted affine at the buffer's near-upright states (as
`value_gradient_stable` computes it: below 1, the policy holds the model's linear loop), and
that policy's largest |u| there.

`milestones`: for each pendulum run (either actor) of an `emrl reproduce` folder, the first
episode after which >= 90% of the 30 starts succeed, the first after which hanging still
succeeds, and the first after which both do (episodes to success): which condition comes last; then,
per variant (the runs' names without the seed, pooled over the folders given), the median and
quartiles of episodes to success as `emrl reproduce` computes them, their sum, how many were
solved, and how steady the runs end: the median success fraction after the last episode, how
many end below 0.9, and the mean success fraction over the last 10 episodes; and how steady
the hanging start is: after how many episodes from the first success on it fails, how many of
those leave the pole at the bottom (a hanging return below 50), its mean success over the last
10 episodes, and the median torque |Omega(pi, 0)| of the saved agents at hanging still.

`fit`: how closely the saved actor's deterministic output follows its own target, the
soft-max mean of the critic over the quadrature grid, at the critic's buffer states (the
states it is fitted at): RMSE, the least-squares slope of output on target (1 = full
amplitude), and the actor's exploration (the mean of sigma_i weighted by P(i|x)); beside it,
the same network started afresh and fitted to the target means by `--iterations` batch EM
iterations: what the network could represent.

`replay`: the next learning episode of a run folder written by `emrl train` (its generators
restored, so the episode is the one the run would have had), then the critic's replay after
it as in training and with one part of it left out in turn: V's passes over the episode's
own control steps (`replay_sweeps=0`), V's passes over the buffer (`value_replay=0`), and
the episode's reflections (with `mirror`); for each, V at rest at ANGLE and its slope in
qdot there, beside V before the episode: which part of the replay moved V there. Also the
episode's start, return and first turning points.

`upright`: training as usual; after each episode, from every third evaluation start (11 of
31, hanging still first), the success fraction of the actor, of the greedy policy in the
learned Q, and (from episode 5) of the greedy policy in R + gamma^hold V(x') with the true
held dynamics and the learned V (9 values of u, each simulated for one hold): if the last
fails too, V is what is wrong, not the model. Then V(q, 0) - V(0, 0) at q = -0.6 ... 0.6 rad
and the actor's Omega(q, 0) there: the value and the policy across the upright.

`holds`: training as `emrl train` does (the same seed, the same run: NumPy's BLAS is held to
one thread, as there, and in `critic`; the other subcommands do not hold it, so their runs are
not `emrl train`'s to the bit). After each episode it prints the evaluation's success fraction
and, of its 31 rollouts, how many end held still (|qdot| < 0.05 rad/s over the last 2 s), the
angles they are held at and the torque that holds them there: whether a policy that fails the
success test has lost the swing-up, or holds the pole a little off the upright, outside the
test's 0.2 rad. Beside them: the actor's torque upright at rest, Omega(0, 0); and at rest
upright and at rest at the median held angle, the critic's V next to the deterministic policy's
own discounted return from there (7 s, the discount of the config), and the mean return of 32
rollouts of the stochastic actor as it acts in training (each draw held `hold` steps): how far
V is off the value of the deterministic policy and of the exploring one it learns from, at the
top and where the pole is held. With `--run` (repeatable), the same columns for each run
folder's saved agent instead, without training (`--set` is then unused).

`ridge-scale`: V of each run folder's saved agent at rest (qdot = 0) at q = -0.5 ... 0.5 rad,
as fitted and with its units re-solved from the same statistics with the ridge scaled by
each input's own spread (`ridge_scale="input"`; near the top cos q varies to second order
only, so the trace-scaled ridge flattens that input most): the angle where V at rest peaks,
V upright and at +-0.2 rad, whether the ridge's form is what puts V's peak off the top.

`subsample`: training as usual (the actor fitted at all the buffer's states unless `--set`
says otherwise); after each episode whose buffer holds more than `--states` states, the
actor's fit of that episode is made again from copies of the agent and its generator, at the
whole buffer and at `--states` of its states drawn at random (`actor_states`), one sample
each and weighted to stand for the whole buffer (`actor_states_weighted`). At the buffer's
states, for each fit: the RMSE of its Omega to the whole buffer's fit, the least-squares slope
of its move (Omega after - before) on the whole buffer's move (1: it moves as far), and its
RMSE to the target it is fitted to (the soft-max mean of the critic); means over the
episodes, per seed and pooled. Does a subsample fit follow its target less far, and does
weighting it restore that?
"""

import argparse
import copy
import dataclasses
import math
import pathlib
import re

import numpy as np
from threadpoolctl import threadpool_limits

import suite
from emrl import config as config_lib
from emrl import evaluation, reproduce, run, value_gradient
from emrl.actor import SoftmaxActor
from emrl.agent import Agent
from emrl.critic import fallen, quadrature_grid, softmax_policy
from suite import rollout
from suite.common import wrap_angle
from suite.controllers import AcrobotLQR

from diagnose_acrobot import held_outcomes, lookahead  # the script beside this one

_HORIZON = 300  # control steps of the oracle's returns
_ORACLE_ROLLOUTS = 2048
_EXTRA_STEPS = 100  # 1 s rollouts of --extra-starts
_EXTRA_NOISE = 1.0  # N m, white noise on the deterministic actor in them
_STILL = 0.05  # rad/s: `holds` counts a rollout held still if |qdot| stays below this
_EXPLORING_ROLLOUTS = 32  # `holds`: rollouts of the stochastic actor from each rest state
_STUCK_RETURN = 50.0  # `milestones`: a hanging return below this left the pole at the bottom
_SLOPE_STEP = 0.1  # rad/s: `energy`'s central difference of the torque in qdot
_TURNS = 8  # `replay`: the episode's first turning points printed


def _evaluation_rollouts(env, policy) -> tuple[np.ndarray, ...]:
    """The policy's rollouts from the evaluation's 31 starts (hanging still first) as
    `evaluation.evaluate` makes them: starts (qpos, qvel), the rollouts (`batch_rollout`'s
    dict), each one's success and the success test's final steps."""
    qpos, qvel = evaluation.initial_states(env, "pendulum")
    out = rollout.batch_rollout(env, policy, qpos, qvel, rollout.episode_steps(env))
    final = int(round(evaluation.FINAL_SECONDS / env.control_timestep()))
    success = evaluation.rollout_success("pendulum", out["qpos"], out["qvel"], final)
    return qpos, qvel, out, success, final


def energy(folder: str, at: float | None = None) -> None:
    loaded = run.load_agent(folder)
    policy = loaded.agent.deterministic_policy
    env = suite.load("pendulum", "swingup")
    qpos, qvel, out, success, _ = _evaluation_rollouts(env, policy)
    start_energy = 0.5 * qvel[:, 0] ** 2 + 9.8 * (np.cos(qpos[:, 0]) - 1.0)
    end_q, end_qdot = wrap_angle(out["qpos"][:, -1, 0]), out["qvel"][:, -1, 0]
    print(f"{'q0':>6} {'qdot0':>6} {'energy J':>8}  {'outcome':<7}  q, qdot at the end")
    for i in np.argsort(start_energy):
        print(f"{qpos[i, 0]:>6.2f} {qvel[i, 0]:>6.2f} {start_energy[i]:>8.1f}  "
              f"{'success' if success[i] else 'fail':<7}  {end_q[i]:+.2f} {end_qdot[i]:+.2f}")
    print(f"torque at rest hanging: {policy(np.array([[-np.pi, 0.0]]))[0, 0]:.4f} N m")
    if at is not None:
        _rest_point(loaded.agent, env, at, "the angle asked for")
    elif not success[0] and abs(end_qdot[0]) < _STILL:  # the pole came to rest off the top
        _rest_point(loaded.agent, env, end_q[0], "where the pole rests from hanging still")


def _rest_point(agent, env, angle: float, why: str) -> None:
    """`energy`'s lines on a rest point at `angle`: the actor's torque and, for the soft-max
    actor, its target's mean (the critic's soft-max over the grid of u) and V there, each with
    its slope in qdot by central differences; the target with the true outcome of each held u
    in place of the critic's model (R + gamma^hold V(x')); the target by Monte Carlo (u
    held, then the deterministic actor for `_HORIZON` steps: `OracleCritic`), and the
    discounted returns over an episode (7 s) of the deterministic actor and, the mean of
    `_EXPLORING_ROLLOUTS`, of the exploring one (whose value V learns)."""
    states = _about_rest(angle)

    def report(name: str, values: np.ndarray, unit: str) -> None:
        print(f"  {name:<32} {values[1]:+7.2f} {unit:<4}  slope in qdot {_qdot_slope(values):+.2f}")

    print(f"at rest at q = {angle:+.2f} ({why}); a torque falling with qdot brakes, so a rest "
          f"point there attracts:")
    report("actor's torque", agent.deterministic_policy(states)[:, 0], "N m")
    if isinstance(agent.actor, SoftmaxActor):
        grid, pi = agent.actor.target_policy(states, agent.critic)
        report("its target (soft-max mean)", pi @ grid, "N m")
    report("V", agent.value(states), "")
    if isinstance(agent.actor, SoftmaxActor):
        cfg = agent.config
        reward, following = held_outcomes(env, states, grid, cfg.hold, cfg.gamma)
        q = reward + cfg.gamma ** cfg.hold * agent.value(following.reshape(-1, 2)).reshape(
            reward.shape)
        report("target, true dynamics and V", softmax_policy(q, cfg.temperature) @ grid, "N m")
        grid, pi = agent.actor.target_policy(states, OracleCritic(agent, env))
        report("target from Monte-Carlo Q", pi @ grid, "N m")
    returns, explored = _returns_from(env, agent, states)
    report("return of the actor", returns, "")
    report("return of the exploring actor", explored, "")


def _about_rest(angle: float) -> np.ndarray:
    """The states (3, 2) at `angle` with qdot -_SLOPE_STEP, 0 and +_SLOPE_STEP."""
    return np.array([[angle, -_SLOPE_STEP], [angle, 0.0], [angle, _SLOPE_STEP]])


def _qdot_slope(values: np.ndarray) -> float:
    """The central difference in qdot of values at `_about_rest`'s three states."""
    return float((values[2] - values[0]) / (2 * _SLOPE_STEP))


def _returns_from(env, agent: Agent, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The discounted returns over an episode (7 s, the config's discount) from `states`
    (N, 2): the deterministic actor's, and the mean of `_EXPLORING_ROLLOUTS` rollouts of the
    exploring one (`_exploring_policy`)."""
    steps = rollout.episode_steps(env)
    discounts = agent.config.gamma ** np.arange(steps)
    deterministic = rollout.batch_rollout(env, agent.deterministic_policy, states[:, :1],
                                          states[:, 1:], steps)
    starts = np.repeat(states, _EXPLORING_ROLLOUTS, axis=0)
    exploring = rollout.batch_rollout(env, _exploring_policy(agent), starts[:, :1], starts[:, 1:],
                                      steps)
    return (deterministic["rewards"] @ discounts,
            (exploring["rewards"] @ discounts).reshape(len(states), -1).mean(axis=1))


def held_q(env, states: np.ndarray, grid: np.ndarray, hold: int, gamma: float, follow,
           horizon: int = _HORIZON) -> np.ndarray:
    """Monte-Carlo Q(x, u_j) (N, J) of a deterministic task: u_j held for `hold` steps from
    each state (angles then velocities), then the batch policy `follow`, for `horizon` steps;
    at most `_ORACLE_ROLLOUTS` rollouts at once (an MjData each)."""
    chunk = max(1, _ORACLE_ROLLOUTS // grid.size)
    nq = states.shape[1] // 2
    values = []
    for start in range(0, states.shape[0], chunk):
        batch = states[start:start + chunk]
        first = np.tile(grid, batch.shape[0])[:, None]
        clock = {"step": 0}

        def policy(observations):
            clock["step"] += 1
            return first if clock["step"] <= hold else follow(observations)

        out = rollout.batch_rollout(env, policy, np.repeat(batch[:, :nq], grid.size, axis=0),
                                    np.repeat(batch[:, nq:], grid.size, axis=0), horizon)
        values.append((out["rewards"] @ gamma ** np.arange(horizon)).reshape(-1, grid.size))
    return np.concatenate(values)


class OracleCritic:
    """Monte-Carlo Q for the actor's quadrature: u held, then `follow` (default: the agent's
    current deterministic actor)."""

    def __init__(self, agent: Agent, env, follow=None):
        self.agent, self.env = agent, env
        self.follow = follow or agent.deterministic_policy
        self._last = None

    def q_grid(self, states: np.ndarray, grid: np.ndarray) -> np.ndarray:
        """Q (N, J) at states and grid; the last call's answer again if asked again (the
        misfit printed after each fit reads the target the fit was given, not a new one)."""
        last = self._last
        if last and np.array_equal(last[0], states) and np.array_equal(last[1], grid):
            return last[2]
        cfg = self.agent.config
        q = held_q(self.env, states, grid, cfg.hold, cfg.gamma, self.follow)
        self._last = (states.copy(), grid.copy(), q)
        return q


def extra_states(env, agent: Agent, starts: int, rng: np.random.Generator) -> np.ndarray:
    """Decision states (<= starts * 100 / hold, 4) of 1 s rollouts of the deterministic actor
    plus N(0, 1) N m noise from fresh acrobot starts (angles ~ U(+-initial_angle), still);
    with `fall_angle`, each rollout's states only until it falls, as a training episode's."""
    angle = env.task.initial_angle
    qpos = rng.uniform(-angle, angle, (starts, 2))
    limit = agent.actor.torque_limit

    def noisy(observations):
        u = agent.deterministic_policy(observations)
        return np.clip(u + _EXTRA_NOISE * rng.standard_normal(u.shape), -limit, limit)

    out = rollout.batch_rollout(env, noisy, qpos, np.zeros_like(qpos), _EXTRA_STEPS)
    states = rollout.observation_vector(out["qpos"], out["qvel"])  # (starts, steps + 1, 4)
    fell = fallen(states.reshape(-1, states.shape[-1]), agent.config).reshape(starts, -1)
    standing = ~np.logical_or.accumulate(fell, axis=1)
    every = agent.config.hold
    return states[:, :-1:every][standing[:, :-1:every]]


def oracle(episodes: int, seed: int, overrides: dict, task: str, follow: str,
           extra_starts: int) -> None:
    domain, task_name = task.split("/")
    if (follow == "lqr" or extra_starts) and domain != "acrobot":
        raise ValueError("--follow lqr and --extra-starts need --task acrobot/balance")
    if extra_starts < 0:
        raise ValueError(f"--extra-starts must be >= 0; got {extra_starts}")
    cfg = config_lib.with_overrides(  # the NGnet learner's config, whose critic is replaced
        config_lib.default_config(domain, task_name, critic="best"),
        {"online_critic": "false", **overrides})
    if extra_starts and not cfg.actor_replay:
        raise ValueError("--extra-starts needs actor_replay > 0 (the actor's fit states)")
    rng, env = run.training_start(cfg, seed)
    agent = Agent(cfg, env.physics.torque_limit())
    eval_env = suite.load(domain, task_name)
    critic = OracleCritic(agent, eval_env,
                          AcrobotLQR(eval_env).batch if follow == "lqr" else None)
    visited = []
    for number in range(1, episodes + 1):
        data = [episode.arrays() for episode in run.run_learning_episode(env, agent, rng)]
        visited.extend(d["states"][:-1] for d in data)
        if extra_starts:
            visited.append(extra_states(eval_env, agent, extra_starts, rng))
        if cfg.actor_replay:  # the last decision states of all episodes, as the learner
            states = np.concatenate(visited)[-cfg.actor_replay:]
            agent.actor.learn(states, None, None, critic, rng)
        else:
            states = np.concatenate([d["states"][:-1] for d in data])
            agent.actor.learn(states, np.concatenate([d["actions"] for d in data]),
                              np.concatenate([d["log_densities"] for d in data]), critic, rng)
        grid, pi = agent.actor.target_policy(states, critic)
        misfit = np.sqrt(np.mean((agent.actor.deterministic(states) - pi @ grid) ** 2))
        result = evaluation.evaluate(eval_env, domain, agent.deterministic_policy)
        hanging = (f", hanging {'yes' if result.hanging_success else 'no'}"
                   if domain == "pendulum" else "")
        decisions = sum(d["actions"].shape[0] for d in data)
        print(f"episode {number:>3} ({decisions} decisions, {len(data)} starts): success "
              f"{result.success_fraction:.2f}{hanging}, solved "
              f"{'yes' if result.solved else 'no'}, evaluation return "
              f"{result.mean_return:.0f}, actor {agent.actor.net.n_units} units, "
              f"{misfit:.2f} from its target (RMSE)", flush=True)


def _training(seed: int, overrides: dict, task: str = "pendulum/swingup",
              actor: str = "softmax"):
    """A fresh default learner as `emrl train` starts it (the pendulum's unless told): (config,
    generator, training env, agent, evaluation env)."""
    domain, name = task.split("/")
    cfg = config_lib.with_overrides(config_lib.default_config(domain, name, actor=actor),
                                    overrides)
    rng, env = run.training_start(cfg, seed)
    return cfg, rng, env, Agent(cfg, env.physics.torque_limit()), suite.load(domain, name)


def _greedy_in_q(agent: Agent):
    """The policy argmax_u Q(x, u) over the actor's quadrature grid (largest pi = largest Q)."""
    def greedy(states):
        grid, pi = agent.actor.target_policy(states, agent.critic)
        return grid[np.argmax(pi, axis=1)][:, None]
    return greedy


@threadpool_limits.wrap(limits=1)  # as run.train, so that the run is `emrl train`'s
def critic_policies(episodes: int, seed: int, overrides: dict, task: str = "pendulum/swingup",
                    actor: str = "softmax") -> None:
    _, rng, env, agent, eval_env = _training(seed, overrides, task, actor)
    domain = task.split("/")[0]
    greedy = _greedy_in_q(agent)

    def softmax_mean(states):
        grid, pi = agent.actor.target_policy(states, agent.critic)
        return (pi @ grid)[:, None]

    def cell(result):
        if domain != "pendulum":
            return f"{result.success_fraction:.2f}"
        swingup = ("never" if math.isinf(result.swingup_time)
                   else f"{result.swingup_time:4.1f}s")
        return f"{result.success_fraction:.2f} {'H' if result.hanging_success else '-'} {swingup}"

    fields = agent.config.value_gradient
    print("episode   actor              greedy Q           soft-max mean of Q"
          + ("  field  loop radius  max |u|" if fields else ""))
    last_field = None
    for number in range(1, episodes + 1):
        agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
        results = [evaluation.evaluate(eval_env, domain, policy)
                   for policy in (agent.deterministic_policy, greedy, softmax_mean)]
        line = f"{number:>7}   " + "   ".join(f"{cell(r):<16}" for r in results)
        if fields and agent.critic.ready:
            line += "  " + _field_loop(agent, last_field)
            last_field = agent.critic.field
        print(line, flush=True)


def _field_loop(agent: Agent, last_field) -> str:
    """The value-gradient critic's field, new or kept since `last_field`, the spectral radius
    of its model's closed loop under the field's soft-max policy at the buffer's DHP states
    (as `value_gradient_stable` computes it), and that policy's largest |u| there."""
    critic = agent.critic
    states = critic.near_states()
    grid, pi = agent.actor.target_policy(states, critic)
    actions = pi @ grid
    radius = value_gradient.closed_loop_radius(critic.model, states, actions)
    return (f"{'new' if critic.field is not last_field else 'kept':<5} {radius:11.3f} "
            f"{np.abs(actions).max():8.1f}")


def upright(episodes: int, seed: int, overrides: dict[str, str]) -> None:
    cfg, rng, env, agent, eval_env = _training(seed, overrides)
    greedy = _greedy_in_q(agent)
    grid = quadrature_grid(agent.torque_limit, cfg.quadrature_points)
    # each u held for one hold on the real pendulum, then the learned V
    true_model_greedy = lookahead(eval_env, agent.critic.value, grid, cfg.hold, cfg.gamma,
                                  lqr=None, depth=1)
    qpos, qvel = evaluation.initial_states(eval_env, "pendulum")
    qpos, qvel = qpos[::3], qvel[::3]
    final = int(round(evaluation.FINAL_SECONDS / eval_env.control_timestep()))
    steps = rollout.episode_steps(eval_env)
    line = np.stack([np.linspace(-0.6, 0.6, 7), np.zeros(7)], axis=1)

    def success(policy):
        out = rollout.batch_rollout(eval_env, policy, qpos, qvel, steps)
        return evaluation.rollout_success("pendulum", out["qpos"], out["qvel"], final).mean()

    print(f"episode  actor greedy true-model   V(q, 0) - V(0, 0) at q = -0.6 ... 0.6 rad"
          f"{'':<12}Omega(q, 0)")
    for number in range(1, episodes + 1):
        agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
        true_model = f"{success(true_model_greedy):.2f}" if number >= 5 else "-"
        value = agent.critic.value(line) - agent.critic.value(np.zeros((1, 2)))[0]
        print(f"{number:>7}  {success(agent.deterministic_policy):5.2f} {success(greedy):6.2f} "
              f"{true_model:>10}   " + " ".join(f"{v:+6.1f}" for v in value) + "   "
              + " ".join(f"{u:+4.1f}" for u in agent.actor.deterministic(line)), flush=True)


@threadpool_limits.wrap(limits=1)  # as run.train: without it, another run (module doc)
def holds(episodes: int, seed: int, overrides: dict[str, str], folders: list[str]) -> None:
    eval_env = suite.load("pendulum", "swingup")
    print(f"{'episode':>7} {'success':>7} {'hanging':>7} {'Omega(0, 0)':>11} {'held still':>10}"
          f"  at q (rad){'':9} torque (N m)   upright: V, return, exploring   held: V, "
          f"return, exploring")
    if folders:
        for folder in folders:
            loaded = run.load_agent(folder)
            print(f"{loaded.episode:>7} {_held(eval_env, loaded.agent)}  {folder}")
        return
    _, rng, env, agent, _ = _training(seed, overrides)
    for number in range(1, episodes + 1):
        agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
        print(f"{number:>7} {_held(eval_env, agent)}", flush=True)


def _held(eval_env, agent: Agent) -> str:
    """`holds`' columns for the agent's deterministic policy: success, hanging, held still,
    and V against the policy's own discounted return from rest upright and from rest at the
    median held angle."""
    _, _, out, success, final = _evaluation_rollouts(eval_env, agent.deterministic_policy)
    still = np.abs(out["qvel"][:, -final - 1:, 0]).max(axis=1) < _STILL
    angles, torques = wrap_angle(out["qpos"][still, -1, 0]), out["actions"][still, -1, 0]
    upright = np.zeros((1, 2))
    columns = (f"{success[1:].mean():>7.2f} {'yes' if success[0] else 'no':>7} "
               f"{agent.actor.deterministic(upright)[0]:>+11.2f} {still.sum():>10}  ")
    if not still.any():
        return columns + "-"
    at_rest = np.array([[0.0, 0.0], [np.median(angles), 0.0]])  # upright, held
    returns, explored = _returns_from(eval_env, agent, at_rest)
    values = agent.critic.value(at_rest)
    return columns + (f"{angles.min():+.3f} .. {angles.max():+.3f}  {torques.min():+.2f} .. "
                      f"{torques.max():+.2f}  " + "  ".join(
                          f"{values[k]:6.1f} {returns[k]:6.1f} {explored[k]:6.1f}"
                          for k in range(2)))


def _exploring_policy(agent: Agent):
    """The stochastic actor as it acts in training, for `batch_rollout`: every `hold` steps
    u ~ P(u|x), clipped, then held; its draws from a generator of its own, so that `holds`
    trains as `emrl train` does."""
    rng, clock = np.random.default_rng(0), {"step": 0}

    def policy(observations):
        if clock["step"] % agent.config.hold == 0:
            u = agent.actor.net.sample(agent.actor.features(observations), rng)
            clock["u"] = np.clip(u, -agent.torque_limit, agent.torque_limit)
        clock["step"] += 1
        return clock["u"]

    return policy


def milestones(folders: list[str]) -> None:
    runs = [path for folder in folders
            for path in sorted(pathlib.Path(folder).glob("runs/pendulum-swingup-*"))]
    if not runs:
        raise SystemExit(f"no pendulum runs under {', '.join(folders)} (runs/...)")
    print(f"{'run':<60} {'set >= 90%':>10} {'hanging':>8} {'solved':>7}")
    groups = {}  # runs by name without the seed: one entry per grid value
    for path in runs:
        rows = run.read_progress(path / "progress.csv")

        def first(test):
            return next((row["episode"] for row in rows if test(row)), "never")

        solved = run.episodes_to_success(rows)
        success = [row["success_fraction"] for row in rows]
        since_solved = rows[solved - 1:] if solved else []
        hanging = run.load_agent(path).agent.deterministic_policy(np.array([[-np.pi, 0.0]]))
        groups.setdefault(re.sub(r"-seed\d+$", "", path.name), []).append(
            (math.inf if solved is None else solved, len(rows) + 1, success[-1],
             reproduce.last_success(rows),
             np.mean([row["hanging_success"] for row in rows[-reproduce.LAST_EPISODES:]]),
             sum(not row["hanging_success"] for row in since_solved), len(since_solved),
             sum(row["hanging_return"] < _STUCK_RETURN for row in since_solved),
             abs(float(hanging[0, 0]))))
        print(f"{path.name:<60} {first(lambda r: r['success_fraction'] >= 0.9):>10} "
              f"{first(lambda r: r['hanging_success']):>8} "
              f"{'never' if solved is None else solved:>7}")
    for name, results in groups.items():
        (solved_at, never, final, last_ten, hanging_ten, hanging_fails, since, stuck,
         push) = (np.array(column) for column in zip(*results))
        quartiles = [reproduce.order_statistic(list(solved_at), q) for q in (0.25, 0.5, 0.75)]
        median, q1, q3 = (reproduce.format_episodes(quartiles[k]) for k in (1, 0, 2))
        print(f"{name}: {len(results)} runs, episodes to success median {median} (IQR "
              f"{q1}-{q3}, sum {np.minimum(solved_at, never).sum():.0f}, never counted as the "
              f"budget + 1), solved {np.isfinite(solved_at).sum()} / "
              f"{len(results)}; success after the last episode: median {np.median(final):.2f},"
              f" {(final < 0.9).sum()} below 0.9; mean over the last 10 episodes "
              f"{last_ten.mean():.2f}; hanging still: from the first success on, failed after "
              f"{hanging_fails.sum()} of {since.sum()} episodes, {stuck.sum()} of them with the "
              f"pole left at the bottom (return < {_STUCK_RETURN:.0f}), mean success over the "
              f"last 10 episodes {hanging_ten.mean():.3f}; |Omega| there after the last "
              f"episode: median {np.median(push):.2f} N m")


def replay(folder: str, angle: float) -> None:
    path = pathlib.Path(folder)
    if not (path / "config.json").exists():
        raise SystemExit(f"{folder}: no config.json (a run folder of `emrl train`)")
    config, seed = run.saved_config(path)
    states = _about_rest(angle)

    def report(name: str, agent: Agent) -> None:
        values = agent.value(states)
        print(f"{name:<46} V {values[1]:+7.2f}  slope in qdot {_qdot_slope(values):+.2f}")

    variants = {"as in training": {}, "without V's passes over the episode":
                {"replay_sweeps": 0}, "without V's passes over the buffer": {"value_replay": 0}}
    if config.mirror:
        variants["without the episode's reflections"] = {"mirror": False}
    for number, (name, changes) in enumerate(variants.items()):
        rng, env = run.training_start(config, seed)
        agent, rows = run.restore(path, rng, env)
        if number == 0:
            print(f"after episode {len(rows)}, at rest at q = {angle:+.2f}:")
            report("before the next episode", agent)
        episodes = run.run_learning_episode(env, agent, rng)
        if number == 0:
            print(f"episode {len(rows) + 1} starts at q = {episodes[0].states[0][0]:+.2f}, "
                  f"qdot = {episodes[0].states[0][1]:+.2f}; return "
                  f"{sum(float(np.sum(e.step_rewards)) for e in episodes):.1f}")
            fine = np.array(episodes[0].step_states)
            turns = np.flatnonzero(np.diff(np.sign(fine[:, 1])) != 0)[:_TURNS]
            print("  its first turns (qdot changes sign), t s: q  " + "  ".join(
                f"{index * env.control_timestep():.2f}: {fine[index, 0]:+.2f}" for index in turns))
        agent.config = agent.critic.config = dataclasses.replace(agent.config, **changes)
        agent.learn_episode(episodes, rng)
        report(f"after it, {name}", agent)


def fit(folder: str, iterations: int) -> None:
    agent = run.load_agent(folder).agent
    if not isinstance(agent.actor, SoftmaxActor):
        raise SystemExit("fit needs a soft-max actor")
    states = agent.critic.buffer_states(agent.config.actor_replay or agent.critic.buffer.shape[0])
    grid, pi = agent.actor.target_policy(states, agent.critic)
    target = pi @ grid

    def report(name, actor):
        output = actor.deterministic(states)
        gates = np.exp(actor.net.log_unit_weights(actor.features(states)))
        exploration = (gates * np.sqrt(actor.net.variances)).sum(axis=1).mean()
        print(f"{name:<34} RMSE {np.sqrt(np.mean((output - target) ** 2)):5.2f}  slope "
              f"{output @ target / (target @ target):5.2f}  exploration std {exploration:5.2f}")

    print(f"{states.shape[0]} buffer states; target mean |u| {np.abs(target).mean():.2f} N m")
    report(f"actor as learned ({agent.config.actor_update} fit)", agent.actor)
    fresh = SoftmaxActor(agent.config, agent.torque_limit)
    fresh.net.fit(fresh.features(states), target[:, None], n_iter=iterations)
    report(f"fresh, {iterations} batch EM iterations", fresh)


def ridge_scale(folders: list[str]) -> None:
    angles = np.linspace(-0.5, 0.5, 41)
    at_rest = np.stack([angles, np.zeros_like(angles)], axis=1)
    upright, below, above = (int(np.abs(angles - q).argmin()) for q in (0.0, -0.2, 0.2))
    print(f"{'ridge scale':<11} {'ridge':>6} {'V peaks at':>10} {'V(0)':>6} {'V(-0.2)':>7} "
          f"{'V(+0.2)':>7} {'peak':>6}  run")
    for folder in folders:
        agent = run.load_agent(folder).agent
        net = agent.critic.v_net
        if net is None:
            raise ValueError(f"{folder}: its critic has no V network")
        for scale in ("trace", "input"):
            net.set_ridge(net.config.ridge, scale)
            values = agent.critic.value(at_rest)
            print(f"{scale:<11} {net.config.ridge:>6g} {angles[values.argmax()]:>+10.3f} "
                  f"{values[upright]:>6.2f} {values[below]:>7.2f} {values[above]:>7.2f} "
                  f"{values.max():>6.2f}  {folder}")


def subsample(episodes: int, seeds: list[int], states: int, overrides: dict) -> None:
    variants = {"whole buffer": {"actor_states": 0},
                f"{states} states": {"actor_states": states, "actor_states_weighted": False},
                f"{states} weighted": {"actor_states": states, "actor_states_weighted": True}}
    print(f"{'seed':>5} {'fit':<16} {'fits':>4} {'RMSE to whole':>13} {'move slope':>10} "
          f"{'RMSE to target':>14}")
    pooled = {name: [] for name in variants}
    for seed in seeds:
        cfg, rng, env, agent, _ = _training(seed, overrides)
        rows = {name: [] for name in variants}
        for _ in range(episodes):
            data = run.run_learning_episode(env, agent, rng)
            if agent.critic.ready and agent.critic.buffer.shape[0] >= states:  # more, with it
                trials = {}
                for name, changes in variants.items():
                    trial, trial_rng = copy.deepcopy(agent), copy.deepcopy(rng)
                    trial.config = trial.critic.config = dataclasses.replace(cfg, **changes)
                    trial.learn_episode(data, trial_rng)
                    trials[name] = trial
                # the critic's replay comes first and is the same in every trial: one buffer
                # and one target for all
                critic = trials["whole buffer"].critic
                at = critic.buffer_states(cfg.actor_replay or critic.buffer.shape[0])
                grid, pi = trials["whole buffer"].actor.target_policy(at, critic)
                target = pi @ grid
                before = agent.actor.deterministic(at)
                whole = trials["whole buffer"].actor.deterministic(at)
                for name, trial in trials.items():
                    output = trial.actor.deterministic(at)
                    rows[name].append((np.sqrt(np.mean((output - whole) ** 2)),
                                       (output - before) @ (whole - before)
                                       / ((whole - before) @ (whole - before)),
                                       np.sqrt(np.mean((output - target) ** 2))))
            agent.learn_episode(data, rng)
        for name, values in rows.items():
            pooled[name] += values
            _subsample_row(str(seed), name, values)
    for name, values in pooled.items():
        _subsample_row("all", name, values)


def _subsample_row(seed: str, name: str, values: list[tuple[float, float, float]]) -> None:
    means = np.mean(values, axis=0) if values else np.full(3, np.nan)
    print(f"{seed:>5} {name:<16} {len(values):>4} {means[0]:>13.3f} {means[1]:>10.2f} "
          f"{means[2]:>14.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    energy_parser = commands.add_parser("energy")
    energy_parser.add_argument("run")
    energy_parser.add_argument("--at", type=float, metavar="ANGLE",
                               help="the torque, its target and V at rest at this angle")
    oracle_parser = commands.add_parser("oracle")
    oracle_parser.add_argument("--episodes", type=int, default=12)
    oracle_parser.add_argument("--seed", type=int, default=0)
    oracle_parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    oracle_parser.add_argument("--task", default="pendulum/swingup",
                               choices=("pendulum/swingup", "acrobot/balance"))
    oracle_parser.add_argument("--follow", default="actor", choices=("actor", "lqr"),
                               help="after the held u, Q follows the actor or the LQR (acrobot)")
    oracle_parser.add_argument("--extra-starts", type=int, default=0, metavar="N",
                               help="N more 1 s rollouts an episode whose states the actor is "
                               "fitted at too (acrobot)")
    critic_parser = commands.add_parser("critic")
    critic_parser.add_argument("--episodes", type=int, default=30)
    critic_parser.add_argument("--seed", type=int, default=0)
    critic_parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    critic_parser.add_argument("--task", default="pendulum/swingup",
                               choices=("pendulum/swingup", "acrobot/balance"))
    critic_parser.add_argument("--actor", default="softmax", choices=("softmax", "gradient"))
    milestones_parser = commands.add_parser("milestones")
    milestones_parser.add_argument("folders", nargs="+")
    upright_parser = commands.add_parser("upright")
    upright_parser.add_argument("--episodes", type=int, default=14)
    upright_parser.add_argument("--seed", type=int, default=1)
    upright_parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    holds_parser = commands.add_parser("holds")
    holds_parser.add_argument("--episodes", type=int, default=18)
    holds_parser.add_argument("--seed", type=int, default=0)
    holds_parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    holds_parser.add_argument("--run", action="append", default=[], metavar="RUN_FOLDER",
                              help="report these saved agents instead of training")
    replay_parser = commands.add_parser("replay")
    replay_parser.add_argument("run")
    replay_parser.add_argument("--at", type=float, required=True, metavar="ANGLE",
                               help="V at rest at this angle")
    fit_parser = commands.add_parser("fit")
    fit_parser.add_argument("run")
    fit_parser.add_argument("--iterations", type=int, default=5)
    ridge_parser = commands.add_parser("ridge-scale")
    ridge_parser.add_argument("folders", nargs="+")
    subsample_parser = commands.add_parser("subsample")
    subsample_parser.add_argument("--episodes", type=int, default=15)
    subsample_parser.add_argument("--seeds", default="68,69,70,71",
                                  help="comma-separated training seeds")
    subsample_parser.add_argument("--states", type=int, default=250)
    subsample_parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    try:
        if args.command == "energy":
            energy(args.run, args.at)
        elif args.command == "milestones":
            milestones(args.folders)
        elif args.command == "replay":
            replay(args.run, args.at)
        elif args.command == "fit":
            fit(args.run, args.iterations)
        elif args.command == "ridge-scale":
            ridge_scale(args.folders)
        elif args.command == "subsample":
            seeds = [int(seed) for seed in args.seeds.split(",")]
            if args.states < 1 or args.episodes < 1 or min(seeds) < 0:
                raise ValueError("--states and --episodes must be >= 1 and seeds >= 0")
            subsample(args.episodes, seeds, args.states, config_lib.parse_overrides(args.set))
        elif args.command == "holds":
            holds(args.episodes, args.seed, config_lib.parse_overrides(args.set), args.run)
        elif args.command == "upright":
            upright(args.episodes, args.seed, config_lib.parse_overrides(args.set))
        elif args.command == "oracle":
            oracle(args.episodes, args.seed, config_lib.parse_overrides(args.set), args.task,
                   args.follow, args.extra_starts)
        else:
            critic_policies(args.episodes, args.seed, config_lib.parse_overrides(args.set),
                            args.task, args.actor)
    except ValueError as error:  # a bad folder or --set: one line, not a traceback
        raise SystemExit(f"diagnose_pendulum.py: {error}") from None


if __name__ == "__main__":
    main()
