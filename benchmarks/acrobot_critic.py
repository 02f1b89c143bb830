"""How far is a trained acrobot critic from Q*? Its soft-max target against the LQR's.

    python benchmarks/acrobot_critic.py RUN_DIR [RUN_DIR ...] [--states 200] [--seed 0]

At `--states` states that the LQR plus N(0, 2^2) N m noise visits from the task's starts
(within 0.5 rad of the upright), each run's critic (its agent.npz) is read on its own
quadrature grid of u and compared with Q_LQR(x, u_j), the 3 s discounted return of u_j held
for `hold` steps, then the LQR (near Q* there; benchmarks/acrobot_margins.py shows that the
actor fitted to the soft-max (14) of Q_LQR balances every start):
- Q's shape in u: the correlation of Q(x, u_j) - mean_j Q(x, u_j) between the critic and
  Q_LQR over all (x, u_j); and the fraction of states whose argmax_j is within one grid step
  of Q_LQR's;
- the soft-max target's mean sum_j pi(u_j|x) u_j from the critic and from Q_LQR, each as an
  RMSE from the LQR's torque, and the run's actor Omega(x) likewise;
- where the critic's error comes from: the same target with the critic's learned model
  replaced by the true dynamics of the held action (Q = R + gamma^hold V(x'), its own V; V + model
  critics only), and the model's next-state error (RMSE over (x, u_j), in the critic's scaled
  state units).
"""

import argparse

import numpy as np

import suite
from emrl import run
from emrl.critic import quadrature_grid, softmax_policy
from suite.controllers import AcrobotLQR

from acrobot_margins import visited_states  # the scripts beside this one
from diagnose_acrobot import held_outcomes
from diagnose_pendulum import held_q

_FALL = 0.5  # rad: the states compared are those of the LQR within this of the upright


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run folders (or agent.npz files)")
    parser.add_argument("--states", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.states < 2:
        parser.error("--states must be >= 2")
    agents = load_acrobot_agents(parser, args.runs)
    rng = np.random.default_rng(args.seed)
    env = suite.load("acrobot", "balance")
    lqr = AcrobotLQR(env)
    states = compared_states(env, lqr, args.states, rng)
    torque = lqr.batch(states)[:, 0]
    print(f"{states.shape[0]} LQR states; the LQR's torque there has std {torque.std():.2f} N m")
    for number, path in enumerate(agents, 1):
        print(f"run {number}: {path}")
    print("torques as RMSE from the LQR's (N m): the critic's soft-max target, Q_LQR's, the "
          "run's actor, and the critic's with the true dynamics")
    print(f"{'run':>4} {'Q shape corr':>12} {'argmax':>7} {'target':>12} "
          f"{'Q_LQR target':>12} {'actor':>10} {'true model':>12} {'model error':>11}")
    reference = {}
    for number, (path, agent) in enumerate(agents.items(), 1):
        cfg = agent.config
        grid = quadrature_grid(agent.torque_limit, cfg.quadrature_points)
        key = (cfg.quadrature_points, cfg.hold, cfg.gamma, cfg.temperature)
        if key not in reference:  # Q_LQR on this grid: the slow part, done once per grid
            q_lqr = held_q(env, states, grid, cfg.hold, cfg.gamma, lqr.batch)
            reference[key] = (q_lqr, softmax_policy(q_lqr, cfg.temperature) @ grid)
        q_lqr, lqr_target = reference[key]
        q = agent.critic.q_grid(states, grid)
        centred, centred_lqr = (q - q.mean(axis=1, keepdims=True),
                                q_lqr - q_lqr.mean(axis=1, keepdims=True))
        shape = np.corrcoef(centred.ravel(), centred_lqr.ravel())[0, 1]
        argmax = np.mean(np.abs(q.argmax(axis=1) - q_lqr.argmax(axis=1)) <= 1)
        target = softmax_policy(q, cfg.temperature) @ grid
        actor = agent.deterministic_policy(states)[:, 0]
        true_target, model_error = "-", "-"
        if agent.critic.model_net is not None:
            rewards, outcomes = held_outcomes(env, states, grid, cfg.hold, cfg.gamma)
            true_q = rewards + cfg.gamma ** cfg.hold * agent.critic.value(
                outcomes.reshape(-1, states.shape[1])).reshape(rewards.shape)
            true_target = f"{rmse(softmax_policy(true_q, cfg.temperature) @ grid, torque):.2f}"
            _, predicted = agent.critic.predict_outcome(np.repeat(states, grid.size, axis=0),
                                                        np.tile(grid, states.shape[0]))
            change = (predicted - outcomes.reshape(-1, states.shape[1])) / agent.critic.state_scale
            model_error = f"{np.sqrt(np.mean(change ** 2)):.3f}"
        print(f"{number:>4} {shape:>12.2f} {argmax:>7.2f} "
              f"{rmse(target, torque):>12.2f} {rmse(lqr_target, torque):>12.2f} "
              f"{rmse(actor, torque):>10.2f} {true_target:>12} {model_error:>11}", flush=True)


def load_acrobot_agents(parser: argparse.ArgumentParser, paths: list[str]) -> dict:
    """The agents of acrobot run folders (or agent.npz files) by path; a file that cannot be
    read, or a run of another domain, ends the script through `parser.error`."""
    try:
        agents = {path: run.load_agent(path).agent for path in paths}
    except (OSError, ValueError) as error:
        parser.error(str(error))
    others = [path for path, agent in agents.items() if agent.config.domain != "acrobot"]
    if others:
        parser.error(f"not acrobot runs: {', '.join(others)}")
    return agents


def compared_states(env, lqr: AcrobotLQR, count: int, rng: np.random.Generator) -> np.ndarray:
    """Up to `count` states (N, 4) that the noisy LQR visits within `_FALL` of the upright."""
    states = visited_states(env, lqr, 40, rng)
    states = states[np.abs(states[:, :2]).max(axis=1) <= _FALL]
    return states[rng.choice(states.shape[0], min(count, states.shape[0]), replace=False)]


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """The root mean square of a - b."""
    return float(np.sqrt(np.mean((a - b) ** 2)))


if __name__ == "__main__":
    main()
