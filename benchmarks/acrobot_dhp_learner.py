"""The soft-max actor on the acrobot with a value-gradient critic from its own transitions.

    python benchmarks/acrobot_dhp_learner.py [--episodes 20] [--seed 0] [--rounds 100]
                                             [--near 0.1] [--min-near 100] [--set KEY=VALUE ...]

The learner of `emrl train acrobot balance` (with the `--set` values; its own NGnet critic
is off: `online_critic=false`, no replay) acts and its actor learns as usual (`actor_replay`
buffer states, the soft-max (14) quadrature fit), but the actor's Q comes from the critic of
benchmarks/acrobot_affine_dhp.py, rebuilt after every episode from the last `advantage_buffer`
decision transitions of all its episodes: an affine model of the held action (least squares
on the transitions within 0.25 rad) and a linear dV/dx by `--rounds` rounds of DHP value
iteration at the buffer's states within `--near` (scaled) of the upright;
Q(x, u_j) = R^(x, u_j) + gamma^hold (the field's line integral along the model's next states).
Until the buffer holds `--min-near` such states the actor does not learn. After every episode
the deterministic actor is evaluated as in `emrl train` (30 starts; solved at >= 90%).
"""

import argparse

import numpy as np

import suite
from emrl import evaluation, run
from emrl.agent import Agent
from emrl.config import default_config, parse_overrides, with_overrides
from emrl.critic import quadrature_grid

from acrobot_value_forms import (affine_model, central_slopes, dual_heuristic, line_integral,
                                 near_upright)


class FieldCritic:
    """Q on the actor's grid from an affine model and a linear dV/dx field (`q_grid` only)."""

    def __init__(self, outcome, field, discount: float):
        self.outcome, self.field, self.discount = outcome, field, discount

    def q_grid(self, states: np.ndarray, grid: np.ndarray) -> np.ndarray:
        """Q (N, J) up to a constant per state, which the soft-max does not see."""
        rewards, following = self.outcome(np.repeat(states, grid.size, axis=0),
                                          np.tile(grid, states.shape[0]))
        following = following.reshape(states.shape[0], grid.size, -1)
        return (rewards.reshape(-1, grid.size)
                + self.discount * line_integral(self.field, following))


def transitions(data: dict[str, np.ndarray]) -> np.ndarray:
    """A trajectory's decision transitions (x, u, R, gamma^k, x'), as the critic's buffer."""
    return np.concatenate([data["states"][:-1], data["actions"][:, None],
                           data["rewards"][:, None], data["discounts"][:, None],
                           data["states"][1:]], axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=100)
    parser.add_argument("--near", type=float, default=0.1)
    parser.add_argument("--min-near", type=int, default=100)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value (repeatable)")
    args = parser.parse_args()
    if args.episodes < 1 or args.rounds < 1 or args.near <= 0 or args.min_near < 10:
        parser.error("--episodes and --rounds must be >= 1, --near > 0, --min-near >= 10")
    try:
        cfg = with_overrides(default_config("acrobot", "balance"),
                             {**parse_overrides(args.set), "online_critic": "false"})
    except ValueError as error:
        parser.error(str(error))
    if not cfg.actor_replay:
        parser.error("needs actor_replay > 0 (the actor's fit states are the buffer's)")
    rng = np.random.default_rng(args.seed)
    env = run.make_env(cfg, int(rng.integers(2**31)))
    agent = Agent(cfg, env.physics.torque_limit())
    eval_env = suite.load("acrobot", "balance")
    scale = np.asarray(cfg.state_scale, dtype=float)
    buffer = np.zeros((0, 2 * scale.size + 3))
    first_solved = None
    grid = quadrature_grid(agent.torque_limit, cfg.quadrature_points)
    for number in range(1, args.episodes + 1):
        data = [episode.arrays() for episode in run.run_learning_episode(env, agent, rng)]
        buffer = np.concatenate([buffer] + [transitions(d) for d in data])[
            -cfg.advantage_buffer:]
        states = buffer[:, :scale.size]
        near = near_upright(states, scale, args.near)
        learned = near.shape[0] >= args.min_near
        if learned:
            affine = affine_model(buffer, scale, agent.torque_limit)
            field = dual_heuristic(affine, central_slopes(affine, scale), None, near, grid,
                                    cfg, args.rounds)
            critic = FieldCritic(affine, field, cfg.gamma ** cfg.hold)
            agent.actor.learn(states[-cfg.actor_replay:], None, None, critic, rng)
        result = evaluation.evaluate(eval_env, "acrobot", agent.deterministic_policy)
        print(f"episode {number:>3} ({len(data)} starts, {near.shape[0]} near states"
              f"{'' if learned else ', actor not fitted'}): success "
              f"{result.success_fraction:.2f}, solved {'yes' if result.solved else 'no'}, "
              f"evaluation return {result.mean_return:.0f}, actor "
              f"{agent.actor.net.n_units} units", flush=True)
        if result.solved and first_solved is None:
            first_solved = number
    print(f"seed {args.seed}: solved first after episode {first_solved or 'never'}; success "
          f"after the last {result.success_fraction:.2f}")


if __name__ == "__main__":
    main()
