"""Which form of V can give the acrobot's actor its target? Values against value gradients.

    python benchmarks/acrobot_value_forms.py [--run RUN_DIR] [--states 100] [--data 600]
                                             [--iterations 60] [--rounds 30] [--seed 0]
                                             [--set KEY=VALUE ...]

At `--states` states that the LQR plus N(0, 2^2) N m noise visits (within 0.5 rad of the
upright, as benchmarks/acrobot_critic.py), Q(x, u_j) = R(x, u_j) + gamma^hold V(x'_j) is formed
with the true dynamics of u_j held (so only V differs between rows) and its soft-max (14) target
compared, as an RMSE, with the LQR's torque. V is:
- V_LQR, the LQR's Monte-Carlo value at x'_j (this is Q_LQR: the target an actor can balance
  with);
- a quadratic in the state fitted by least squares to V_LQR at `--data` other LQR states;
- V read from a field dV/dx, polynomial of degree 1, 2 or 3 in the state, fitted by least
  squares to V_LQR's gradients there (central differences), V(x'_j) - V(x'_0) by the trapezoid
  rule along the grid's next states (the level of V does not enter the soft-max);
  the linear one also acts: the soft-max mean of its Q with the true dynamics, held, from the
  30 evaluation starts for 5 s (balanced as in benchmarks/diagnose_acrobot.py);
- the same linear field learned without V_LQR, by `--rounds` rounds of dual heuristic
  programming (DHP, Werbos 1992: dV/dx toward dR/dx + gamma^hold (dx'/dx)' dV/dx(x'), the
  derivatives by central differences of the held action's outcome) at those states: of the
  LQR's own closed loop (u = LQR(x) at the perturbed states too), and as value iteration (u
  the soft-max target of the field's own Q, held while x is perturbed), both through the
  true dynamics;
with `--run` (an acrobot run of the held-action V + model critic), also: the LQR's DHP
through the run's learned model; DHP value iteration through it with the slopes of its units'
linear maps (sum_i N_i(x) W_i, the gates' derivatives left out); DHP value iteration through
an affine model (x' affine and R quadratic in (x, u), least squares on the run's buffer
transitions within 0.25 rad), at the LQR states and at the run's own buffer states near the
upright (every DHP row acting as above); on the run's buffer states, the quadratic fitted to
V_LQR there and the quadratic found by `--iterations` rounds of fitted value iteration toward
the soft-max value through the model (V = 0 where the run's critic calls a state fallen);
and the run's own V. The task's config (with `--set`), or the run's, gives the grid, hold,
discount and temperature.
"""

import argparse
import itertools

import numpy as np

import suite
from emrl import evaluation, run
from emrl.config import default_config, parse_overrides, with_overrides
from emrl.critic import fallen, quadrature_grid, softmax_policy
from emrl.value_gradient import near_upright
from suite import rollout
from suite.controllers import AcrobotLQR

from acrobot_critic import compared_states, rmse  # the scripts beside this one
from diagnose_acrobot import balanced, held, held_outcomes
from diagnose_pendulum import held_q

_DIFFERENCE = 1e-3  # central-difference step, in units of the state scale
_AFFINE_ANGLE = 0.25  # rad: the buffer's transitions the affine model is fitted to
_NEAR = 0.2  # the buffer states "near the upright": |x / state_scale| below this


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", help="a V + model acrobot run folder (or agent.npz)")
    parser.add_argument("--states", type=int, default=100)
    parser.add_argument("--data", type=int, default=600)
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--rounds", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value of the task (repeatable; not with --run)")
    args = parser.parse_args()
    if args.states < 2 or args.data < 20 or args.iterations < 1 or args.rounds < 1:
        parser.error("--states must be >= 2, --data >= 20, --iterations and --rounds >= 1")
    agent = None
    try:
        if args.run:
            if args.set:
                parser.error("--set applies to the task's config; a run brings its own")
            agent = run.load_agent(args.run).agent
            if (agent.config.domain != "acrobot" or agent.critic.model_net is None
                    or agent.config.model_step):
                parser.error(f"{args.run}: not an acrobot run of the held-action V + model "
                             "critic")
            config = agent.config
        else:
            config = with_overrides(default_config("acrobot", "balance", critic="best"),
                                    parse_overrides(args.set))
    except (OSError, ValueError) as error:
        parser.error(str(error))
    rng = np.random.default_rng(args.seed)
    env = suite.load("acrobot", "balance")
    lqr = AcrobotLQR(env)
    grid = quadrature_grid(env.physics.torque_limit(), config.quadrature_points)
    scale = np.asarray(config.state_scale, dtype=float)
    states = compared_states(env, lqr, args.states, rng)
    data = compared_states(env, lqr, args.data, rng)
    torque = lqr.batch(states)[:, 0]
    rewards, following = held_outcomes(env, states, grid, config.hold, config.gamma)
    discount = config.gamma ** config.hold

    def value_lqr(x):
        return held_q(env, x, np.zeros(1), 0, config.gamma, lqr.batch)[:, 0]

    def target(next_values):
        q = rewards + discount * next_values
        return rmse(softmax_policy(q, config.temperature) @ grid, torque)

    def balance(field):
        """How many of the 30 evaluation starts the soft-max mean of the field's Q, true
        dynamics, balances (5 s)."""
        def policy(observations):
            step_rewards, outcomes = held_outcomes(env, observations, grid, config.hold,
                                                   config.gamma)
            q = step_rewards + discount * line_integral(field, outcomes)
            return (softmax_policy(q, config.temperature) @ grid)[:, None]
        count = balanced(env, held(policy, config.hold), evaluation.N_STATES)
        return f"; acting by it, balanced {count} / {evaluation.N_STATES}"

    def target_of(value):
        return target(value(following.reshape(-1, scale.size)).reshape(rewards.shape))

    print(f"{states.shape[0]} compared states, {data.shape[0]} fit states; soft-max targets "
          f"as RMSE from the LQR's torque (its std there {torque.std():.2f} N m)")
    print(f"  V_LQR by Monte Carlo: {target_of(value_lqr):.2f}")
    values = value_lqr(data)
    quadratic = _least_squares(data, values, scale, 2)
    print(f"  quadratic V fitted to V_LQR: {target_of(quadratic):.2f} "
          f"(fit RMSE {rmse(quadratic(data), values):.2f}, V_LQR {values.min():.0f}-"
          f"{values.max():.0f})")
    steps = np.diag(scale * _DIFFERENCE)
    gradients = np.stack([(value_lqr(data + step) - value_lqr(data - step)) / (2 * step[k])
                          for k, step in enumerate(steps)], axis=1)
    for degree in (1, 2, 3):
        field = _least_squares(data, gradients, scale, degree)
        print(f"  dV/dx of degree {degree} fitted to V_LQR's gradients: "
              f"{target(line_integral(field, following)):.2f} (relative fit error "
              f"{_relative_error(field(data), gradients):.2f})"
              + (balance(field) if degree == 1 else ""), flush=True)

    def true_outcome(x, u):
        out = rollout.batch_rollout(env, lambda _: u[:, None], x[:, :2], x[:, 2:], config.hold)
        return (out["rewards"] @ config.gamma ** np.arange(config.hold),
                rollout.observation_vector(out["qpos"][:, -1], out["qvel"][:, -1]))

    def lqr_torque(x):
        return lqr.batch(x)[:, 0]

    dhp = {"DHP of the LQR's closed loop": (
               true_outcome, central_slopes(true_outcome, scale, lqr_torque), lqr_torque, data),
           "DHP value iteration": (true_outcome, central_slopes(true_outcome, scale), None,
                                   data)}
    if agent is not None:
        model = agent.critic.predict_outcome
        dhp["DHP of the LQR's closed loop through the run's model"] = (
            model, central_slopes(model, scale, lqr_torque), lqr_torque, data)
        dhp["DHP value iteration through the run's model, its units' slopes"] = (
            model, _local_slopes(agent.critic), None, data)
        affine = affine_model(agent.critic.buffer, scale, env.physics.torque_limit())
        near = near_upright(agent.critic.buffer[:, :scale.size], scale, _NEAR)
        dhp["DHP value iteration through an affine model of the run's buffer"] = (
            affine, central_slopes(affine, scale), None, data)
        dhp[f"the same at the run's {near.shape[0]} buffer states within {_NEAR:g} "
            "(scaled) of the upright"] = (affine, central_slopes(affine, scale), None, near)
    for name, (outcome, slopes, policy, fit_states) in dhp.items():
        field = dual_heuristic(outcome, slopes, policy, fit_states, grid, config, args.rounds)
        print(f"  dV/dx of degree 1 by {args.rounds} rounds of {name}: "
              f"{target(line_integral(field, following)):.2f} (relative error from V_LQR's "
              f"gradients {_relative_error(field(data), gradients):.2f}){balance(field)}",
              flush=True)
    if agent is None:
        return
    critic = agent.critic
    buffer = critic.buffer[:, :scale.size]
    values = value_lqr(buffer)
    quadratic = _least_squares(buffer, values, scale, 2)
    print(f"  run {args.run}")
    print(f"  quadratic V fitted to V_LQR at the run's {buffer.shape[0]} buffer states: "
          f"{target_of(quadratic):.2f} (fit RMSE {rmse(quadratic(buffer), values):.2f}, V_LQR "
          f"{values.min():.0f}-{values.max():.0f}, mean {values.mean():.0f})")
    iterated = _value_iteration(critic, buffer, grid, scale, args.iterations)
    print(f"  quadratic V by {args.iterations} rounds of value iteration through the run's "
          f"model: {target_of(iterated):.2f}")
    print(f"  the run's V: {target_of(critic.value):.2f}")


def _polynomial(states: np.ndarray, scale: np.ndarray, degree: int) -> np.ndarray:
    """The monomials of the scaled state up to `degree`, a constant first, (N, F)."""
    z = np.atleast_2d(states) / scale
    columns = [np.ones((z.shape[0], 1))]
    for order in range(1, degree + 1):
        for combination in itertools.combinations_with_replacement(range(z.shape[1]), order):
            columns.append(np.prod(z[:, list(combination)], axis=1, keepdims=True))
    return np.concatenate(columns, axis=1)


def _least_squares(states, targets, scale, degree: int):
    """The polynomial of `degree` fitted by least squares to `targets` (N,) or (N, K)."""
    coefficients = np.linalg.lstsq(_polynomial(states, scale, degree), targets, rcond=None)[0]
    return lambda x: _polynomial(x, scale, degree) @ coefficients


def line_integral(field, following: np.ndarray) -> np.ndarray:
    """V(x'_j) - V(x'_0) (N, J) from a gradient field, by the trapezoid rule along j."""
    middle = 0.5 * (following[:, 1:] + following[:, :-1])
    step = following[:, 1:] - following[:, :-1]
    rise = (field(middle.reshape(-1, step.shape[2])).reshape(step.shape) * step).sum(axis=2)
    return np.concatenate([np.zeros((rise.shape[0], 1)), np.cumsum(rise, axis=1)], axis=1)


def _relative_error(estimate: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(((estimate - truth) ** 2).sum() / (truth ** 2).sum()))


def dual_heuristic(outcome, slopes, policy, states, grid, config, rounds: int):
    """A linear field dV/dx fitted `rounds` times by least squares toward the DHP targets
    dR/dx + gamma^hold (dx'/dx)' dV/dx(x') at `states` (0 beyond a fall); `outcome(x, u)`
    gives the held action's reward (N,) and next state (N, S), `slopes(x, u)` their
    derivatives in x, (N, S) and (N, S, S) (row k: d/dx_k). u = `policy(x)`, or with none the
    soft-max target of the field's own Q on the grid (its outcomes at `states` taken once)."""
    scale = np.asarray(config.state_scale, dtype=float)
    features = _polynomial(states, scale, 1)
    coefficients = np.zeros((features.shape[1], scale.size))

    def field(x):
        return np.where(fallen(x, config)[:, None], 0.0,
                        _polynomial(x, scale, 1) @ coefficients)

    if policy is None:
        rewards, following = outcome(np.repeat(states, grid.size, axis=0),
                                     np.tile(grid, states.shape[0]))
        rewards = rewards.reshape(-1, grid.size)
        following = following.reshape(rewards.shape + (scale.size,))
    for _ in range(rounds):
        if policy is None:
            q = rewards + config.gamma ** config.hold * line_integral(field, following)
            actions = softmax_policy(q, config.temperature) @ grid
        else:
            actions = policy(states)
        _, after = outcome(states, actions)
        reward_slope, state_slope = slopes(states, actions)
        targets = reward_slope + config.gamma ** config.hold * np.einsum(
            "nks,ns->nk", state_slope, field(after))
        coefficients = np.linalg.lstsq(features, targets, rcond=None)[0]
    return field


def central_slopes(outcome, scale: np.ndarray, policy=None):
    """`slopes` for `dual_heuristic` by central differences of `outcome`; with `policy`, of
    the closed loop (u = policy(x) at the perturbed states), else with u held fixed."""
    steps = np.diag(scale * _DIFFERENCE)

    def slopes(states, actions):
        reward_slope = np.empty_like(states)
        state_slope = np.empty(states.shape + (states.shape[1],))
        for k, step in enumerate(steps):
            (up_reward, up_state), (down_reward, down_state) = (
                outcome(states + sign * step,
                        actions if policy is None else policy(states + sign * step))
                for sign in (1, -1))
            reward_slope[:, k] = (up_reward - down_reward) / (2 * step[k])
            state_slope[:, k] = (up_state - down_state) / (2 * step[k])
        return reward_slope, state_slope
    return slopes


def affine_model(buffer: np.ndarray, scale: np.ndarray, torque_limit: float):
    """`outcome(x, u)` of least squares on the buffer's held-action transitions whose angles
    are within `_AFFINE_ANGLE` rad: x' affine in (x, u), R quadratic in (x, u) (scaled)."""
    size = scale.size
    states, actions = buffer[:, :size], buffer[:, size]
    rows = np.abs(states[:, :size // 2]).max(axis=1) <= _AFFINE_ANGLE
    inputs = np.concatenate([states, actions[:, None]], axis=1)[rows]
    input_scale = np.append(scale, torque_limit)
    change = np.linalg.lstsq(_polynomial(inputs, input_scale, 1),
                             buffer[rows, size + 3:] - states[rows], rcond=None)[0]
    reward = np.linalg.lstsq(_polynomial(inputs, input_scale, 2), buffer[rows, size + 1],
                             rcond=None)[0]

    def outcome(x, u):
        joined = np.concatenate([x, np.broadcast_to(np.reshape(u, (-1, 1)), (len(x), 1))],
                                axis=1)
        return (_polynomial(joined, input_scale, 2) @ reward,
                x + _polynomial(joined, input_scale, 1) @ change)
    return outcome


def _local_slopes(critic):
    """`slopes` from the critic's model NGnet without its gates' derivatives: the slope of
    sum_i N_i(x) W_i, the units' linear maps weighted where x is (held-action model only)."""
    net, scale, hold = critic.model_net, critic.state_scale, critic.config.hold
    steps = np.diag(scale * _DIFFERENCE)

    def slopes(states, actions):
        inputs = critic._inputs(states, actions)
        weights = np.exp(net.log_unit_weights(inputs))  # (N, M)
        mixed = (weights @ net.regressors.reshape(net.n_units, -1)).reshape(
            states.shape[0], net.output_dim, net.input_dim + 1)[:, :, :-2]  # d/d features
        feature_slope = np.stack([(critic.features(states + step) - critic.features(
            states - step)) / (2 * step[k]) for k, step in enumerate(steps)], axis=1)
        output_slope = np.einsum("nkf,nof->nko", feature_slope, mixed)  # (N, S, S + 1)
        state_slope = np.eye(scale.size) + output_slope[:, :, :-1] * scale
        return hold * output_slope[:, :, -1], state_slope
    return slopes


def _value_iteration(critic, states, grid, scale, iterations: int):
    """A quadratic V iterated toward the soft-max value of R^ + gamma^hold V(x^') at `states`,
    through the critic's learned model; V = 0 at fallen states."""
    cfg = critic.config
    rewards, following = critic.predict_outcome(np.repeat(states, grid.size, axis=0),
                                                np.tile(grid, states.shape[0]))
    rewards = rewards.reshape(-1, grid.size)
    features = _polynomial(states, scale, 2)
    ends = fallen(following, cfg)
    following = _polynomial(following, scale, 2)
    coefficients = np.zeros(features.shape[1])
    for _ in range(iterations):
        next_values = np.where(ends, 0.0, following @ coefficients).reshape(rewards.shape)
        q = rewards + cfg.gamma ** cfg.hold * next_values
        soft_value = (softmax_policy(q, cfg.temperature) * q).sum(axis=1)
        coefficients = np.linalg.lstsq(features, soft_value, rcond=None)[0]

    def value(x):
        return np.where(fallen(x, cfg), 0.0, _polynomial(x, scale, 2) @ coefficients)
    return value


if __name__ == "__main__":
    main()
