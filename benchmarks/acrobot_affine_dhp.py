"""Can a learner's own acrobot data give a balancing target? DHP through an affine model of it.

    python benchmarks/acrobot_affine_dhp.py RUN_DIR [RUN_DIR ...] [--rounds 100] [--near 0.1]
                                            [--states 100] [--seed 0]

For each acrobot run (its agent.npz: only its critic's buffer of held-action transitions is
used, not its networks): an affine model of the held action (x' affine, R quadratic in (x, u);
least squares on the buffer's transitions within 0.25 rad, benchmarks/acrobot_value_forms.py),
then a linear field dV/dx by `--rounds` rounds of DHP value iteration through that model at
the buffer's states within `--near` (|x / state_scale|) of the upright. The field then acts:
u = the soft-max (14) mean of Q(x, u_j) = R(x, u_j) + gamma^hold V(x'_j), V(x'_j) - V(x'_0) by
the field's line integral, u held, from the task's 30 evaluation starts for 5 s (balanced:
both links within 0.2 rad of the upright for the last 2 s; benchmarks/diagnose_acrobot.py),
with the true dynamics of each held u_j in the lookahead and with the affine model's. Beside
each, the target's RMSE from the LQR's torque at the LQR's states (acrobot_critic.py; the
LQR's own Q gives 0.30 N m there). The run's grid, hold, discount and temperature are used.
"""

import argparse

import numpy as np

import suite
from emrl import evaluation
from emrl.critic import quadrature_grid, softmax_policy
from emrl.value_gradient import near_upright
from suite.controllers import AcrobotLQR

from acrobot_critic import compared_states, load_acrobot_agents, rmse  # the scripts beside this one
from acrobot_value_forms import affine_model, central_slopes, dual_heuristic, line_integral
from diagnose_acrobot import balanced, held, held_outcomes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="acrobot run folders (or agent.npz files)")
    parser.add_argument("--rounds", type=int, default=100)
    parser.add_argument("--near", type=float, default=0.1)
    parser.add_argument("--states", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.rounds < 1 or args.near <= 0 or args.states < 2:
        parser.error("--rounds must be >= 1, --near > 0 and --states >= 2")
    agents = load_acrobot_agents(parser, args.runs)
    env = suite.load("acrobot", "balance")
    lqr = AcrobotLQR(env)
    states = compared_states(env, lqr, args.states, np.random.default_rng(args.seed))
    torque = lqr.batch(states)[:, 0]
    print(f"{'run':>4} {'near states':>11} {'true dynamics: target':>22} {'balanced':>9} "
          f"{'affine model: target':>21} {'balanced':>9}")
    for number, (path, agent) in enumerate(agents.items(), 1):
        cfg = agent.config
        grid = quadrature_grid(agent.torque_limit, cfg.quadrature_points)
        scale = np.asarray(cfg.state_scale, dtype=float)
        buffer = agent.critic.buffer
        affine = affine_model(buffer, scale, agent.torque_limit)
        near = near_upright(buffer[:, :scale.size], scale, args.near)
        if near.shape[0] < 2 * (scale.size + 1):
            print(f"{number:>4} {near.shape[0]:>11}   too few states near the upright")
            continue
        field = dual_heuristic(affine, central_slopes(affine, scale), None, near, grid, cfg,
                                args.rounds)
        row = [f"{number:>4} {near.shape[0]:>11}"]
        for lookahead in (_true_lookahead(env, grid, cfg), _model_lookahead(affine, grid)):
            def policy(observations, lookahead=lookahead):
                rewards, following = lookahead(observations)
                q = rewards + cfg.gamma ** cfg.hold * line_integral(field, following)
                return (softmax_policy(q, cfg.temperature) @ grid)[:, None]
            count = balanced(env, held(policy, cfg.hold), evaluation.N_STATES)
            row.append(f"{rmse(policy(states)[:, 0], torque):>22.2f} "
                       f"{count:>4} / {evaluation.N_STATES}")
        print(" ".join(row), f" {path}", flush=True)


def _true_lookahead(env, grid, cfg):
    """The true reward (N, J) and next state (N, J, S) of each u_j held, at states (N, S)."""
    return lambda states: held_outcomes(env, states, grid, cfg.hold, cfg.gamma)


def _model_lookahead(outcome, grid):
    """The same from a model `outcome(x, u)`."""
    def lookahead(states):
        rewards, following = outcome(np.repeat(states, grid.size, axis=0),
                                     np.tile(grid, states.shape[0]))
        return (rewards.reshape(-1, grid.size),
                following.reshape(states.shape[0], grid.size, -1))
    return lookahead


if __name__ == "__main__":
    main()
