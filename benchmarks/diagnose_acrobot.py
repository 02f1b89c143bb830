"""Can the critic's V NGnet hold the acrobot's value well enough to balance? Lookahead tests.

    python benchmarks/diagnose_acrobot.py [--episodes 40] [--noise 4] [--starts 10] [--seed 0]
                                          [--sweeps 10] [--depth 1] [--set KEY=VALUE ...]

Data: the LQR plus N(0, noise^2) N m held for `hold` steps (as the learner acts), from the
task's starts, 3 s each; its decision states, and the value V_LQR(x) of each by Monte Carlo
(the LQR from x for 5 s, discount gamma per step). The critic's V NGnet (the default config's
network and inputs) is fitted to those values by `--sweeps` shuffled passes of its on-line EM,
as in replay (`--set critic_net.init_width=0.1`, say, changes that network), then refined by
20 batch EM iterations, and each is compared with them on states it did not see. Then
policies are rolled out for 5 s from the first `--starts` evaluation starts (balanced: both
links within 0.2 rad of the upright for the last 2 s), each greedy over the actor's
quadrature grid of u with the true dynamics of a held action,
u = argmax_u R(x, u) + gamma^hold V(x'(x, u)) (with `--depth H` > 1: after u, the LQR for
H - 1 more holds, then V: the lookahead's outcomes spread further apart before V is read):
- V = V_LQR by Monte Carlo at x' (what a perfect critic of the LQR would give);
- V = the NGnet fitted on-line, and the same refined by batch EM;
- V = a quadratic in the state fitted by least squares to the same values (a form that the
  LQR's own value, c - x'Px near the upright, has).
If the first balances and the NGnets do not, the critic's form of V, not its data, is what
stops the learner. The LQR itself, held like the learner, is the reference.
"""

import argparse
import dataclasses

import numpy as np

import suite
from emrl import config as config_lib
from emrl import evaluation
from emrl.critic import quadrature_grid
from emrl.features import StateFeatures
from emrl.ngnet import NGnet
from suite import rollout
from suite.common import wrap_angle
from suite.controllers import AcrobotLQR

_DATA_STEPS = 300  # 3 s episodes of the behaviour
_VALUE_STEPS = 500  # 5 s Monte-Carlo horizon of V_LQR
_TEST_STEPS = 500  # 5 s test rollouts


def held(policy, hold: int):
    """A batch policy that decides every `hold` calls and repeats its action in between."""
    memory = {"calls": 0, "action": None}

    def act(observations):
        if memory["calls"] % hold == 0:
            memory["action"] = policy(observations)
        memory["calls"] += 1
        return memory["action"]
    return act


def split(observations):
    half = observations.shape[1] // 2
    return observations[:, :half], observations[:, half:]


def lqr_value(env, lqr, observations, gamma):
    """V_LQR of observation vectors (B, 4) by a 5 s rollout of the LQR, (B,)."""
    qpos, qvel = split(observations)
    out = rollout.batch_rollout(env, lqr.batch, qpos, qvel, _VALUE_STEPS)
    return out["rewards"] @ gamma ** np.arange(_VALUE_STEPS)


def held_outcomes(env, states, grid, hold, gamma, lqr=None, depth=1):
    """The true discounted reward (N, J) and last state (N, J, S) of u_j held for `hold` steps
    from each state (angles, then velocities); with `depth` > 1 the LQR acts for `depth` - 1
    holds after u (`lqr` is used only then). Any hinge-joint task of the suite."""
    batch, points = states.shape[0], grid.size
    qpos, qvel = split(np.repeat(states, points, axis=0))
    actions = np.tile(grid, batch)[:, None]
    decisions = iter([actions] + [None] * (depth - 1))

    def first_u_then_lqr(x):
        chosen = next(decisions)
        return lqr.batch(x) if chosen is None else chosen

    steps = hold * depth
    out = rollout.batch_rollout(env, held(first_u_then_lqr, hold), qpos, qvel, steps)
    reward = (out["rewards"] @ gamma ** np.arange(steps)).reshape(batch, points)
    following = rollout.observation_vector(out["qpos"][:, -1], out["qvel"][:, -1])
    return reward, following.reshape(batch, points, -1)


def lookahead(env, value, grid, hold, gamma, lqr, depth):
    """The greedy policy in R(x, u) + gamma^hold value(x') with the true held dynamics; with
    `depth` > 1 the LQR acts for the holds after u before `value` is read (`held_outcomes`)."""
    def policy(observations):
        reward, following = held_outcomes(env, observations, grid, hold, gamma, lqr, depth)
        values = value(following.reshape(-1, following.shape[-1])).reshape(reward.shape)
        q = reward + gamma ** (hold * depth) * values
        return grid[np.argmax(q, axis=1)][:, None]
    return policy


def balanced(env, policy, starts: int) -> int:
    qpos, qvel = evaluation.initial_states(env, "acrobot")
    out = rollout.batch_rollout(env, policy, qpos[:starts], qvel[:starts], _TEST_STEPS)
    final = int(round(evaluation.FINAL_SECONDS / env.control_timestep()))
    return int(evaluation.rollout_success("acrobot", out["qpos"], out["qvel"], final).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--noise", type=float, default=4.0)
    parser.add_argument("--starts", type=int, default=10)
    parser.add_argument("--sweeps", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--depth", type=int, default=1)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    if min(args.episodes, args.starts, args.depth) < 1 or args.sweeps < 0 or args.noise < 0:
        parser.error("--episodes, --starts and --depth must be >= 1, --sweeps and --noise >= 0")
    try:
        cfg = config_lib.with_overrides(
            config_lib.default_config("acrobot", "balance", critic="best"),
            config_lib.parse_overrides(args.set))
    except ValueError as error:
        parser.error(str(error))
    rng = np.random.default_rng(args.seed)
    env = suite.load("acrobot", "balance")
    lqr, umax, gamma, hold = AcrobotLQR(env), env.physics.torque_limit(), cfg.gamma, cfg.hold

    def behaviour(observations):
        noise = args.noise * rng.standard_normal((observations.shape[0], 1))
        return lqr.batch(observations) + noise

    angle = env.task.initial_angle
    qpos0 = rng.uniform(-angle, angle, (args.episodes, 2))
    out = rollout.batch_rollout(env, held(behaviour, hold), qpos0, np.zeros_like(qpos0),
                                _DATA_STEPS)
    states = rollout.observation_vector(wrap_angle(out["qpos"][:, :-1:hold]),
                                        out["qvel"][:, :-1:hold]).reshape(-1, 4)
    values = lqr_value(env, lqr, states, gamma)
    order = rng.permutation(states.shape[0])
    test, train = order[:states.shape[0] // 5], order[states.shape[0] // 5:]
    print(f"{states.shape[0]} decision states of the LQR + N(0, {args.noise:g}^2) held "
          f"{hold} steps; V_LQR from {values.min():.1f} to {values.max():.1f}")

    features = StateFeatures(cfg.state_scale, cfg.periodic_inputs)
    widths = np.broadcast_to(np.asarray(cfg.critic_net.init_width, float),
                             (features.dim + 1,))[:-1]
    net = NGnet(features.dim, 1, dataclasses.replace(
        cfg.critic_net, init_width=tuple(float(w) for w in widths)))
    inputs = features(states)
    for _ in range(args.sweeps):
        rows = train[rng.permutation(train.size)]
        net.partial_fit(inputs[rows], values[rows, None], batch_size=cfg.replay_batch)
    refined = NGnet.from_state_dict(net.state_dict()).fit(inputs[train], values[train, None],
                                                          n_iter=20)
    for name, candidate in (("on-line EM", net), ("refined by batch EM", refined)):
        fitted = candidate.predict(inputs[test])[:, 0]
        error = fitted - values[test]
        print(f"V NGnet, {name}: {candidate.n_units} units; on {test.size} unseen states RMSE "
              f"{np.sqrt(np.mean(error ** 2)):.2f}, correlation "
              f"{np.corrcoef(fitted, values[test])[0, 1]:.3f}")

    def quadratic_features(observations):
        rows, columns = np.triu_indices(observations.shape[1])
        products = observations[:, rows] * observations[:, columns]
        return np.concatenate([np.ones((observations.shape[0], 1)), observations, products], 1)

    coefficients = np.linalg.lstsq(quadratic_features(states[train]), values[train],
                                   rcond=None)[0]
    fitted = quadratic_features(states[test]) @ coefficients
    print(f"quadratic V: on {test.size} unseen states RMSE "
          f"{np.sqrt(np.mean((fitted - values[test]) ** 2)):.2f}, correlation "
          f"{np.corrcoef(fitted, values[test])[0, 1]:.3f}")

    grid = quadrature_grid(umax, cfg.quadrature_points)
    values_by_name = {
        "V_LQR (Monte Carlo)": lambda x: lqr_value(env, lqr, x, gamma),
        "the V NGnet (on-line)": lambda x: net.predict(features(x))[:, 0],
        "the V NGnet (refined)": lambda x: refined.predict(features(x))[:, 0],
        "the quadratic V": lambda x: quadratic_features(x) @ coefficients,
    }
    policies = {"LQR, held": held(lqr.batch, hold)}
    for name, value in values_by_name.items():
        policies[f"lookahead on {name}"] = held(
            lookahead(env, value, grid, hold, gamma, lqr, args.depth), hold)
    for name, policy in policies.items():
        print(f"{name:<34} balanced {balanced(env, policy, args.starts)} / {args.starts}",
              flush=True)


if __name__ == "__main__":
    main()
