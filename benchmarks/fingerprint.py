"""A learner's fingerprint: its networks' unit counts and statistic sums after a few episodes.

    python benchmarks/fingerprint.py [--task pendulum/swingup] [--episodes 10] [--seed 3]
                                     [--critic default] [--set KEY=VALUE ...]

Run it before and after a change meant to leave every number as it was (a faster way to
compute the same thing): the printed sums, with all their digits, must be equal.
"""

import argparse

import numpy as np

import suite
from emrl import run
from emrl.agent import Agent
from emrl.config import CRITICS, default_config, parse_overrides, with_overrides


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="pendulum/swingup",
                        choices=[f"{d}/{t}" for d, t in suite.ALL_TASKS])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--critic", default="default", choices=("default", *CRITICS))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value (repeatable)")
    args = parser.parse_args()
    if args.episodes < 1 or args.seed < 0:
        parser.error(f"--episodes must be >= 1 and --seed >= 0; got {args.episodes}, {args.seed}")
    domain, task = args.task.split("/")
    try:
        config = with_overrides(default_config(domain, task, critic=args.critic),
                                parse_overrides(args.set))
    except ValueError as error:
        parser.error(str(error))
    rng = np.random.default_rng(args.seed)
    env = run.make_env(config, args.seed)
    agent = Agent(config, env.physics.torque_limit())
    for _ in range(args.episodes):
        agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
    for name, net in agent.nets().items():
        print(f"{name}: {net.n_units} units, sum of x~x~' statistics "
              f"{float(net.statistics()['xx'].sum())!r}, sum of regressors "
              f"{float(net.regressors.sum())!r}")


if __name__ == "__main__":
    main()
