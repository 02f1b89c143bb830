"""A learner's fingerprint: its nets' unit counts and sums after a few episodes, all digits.

    python benchmarks/fingerprint.py [--task pendulum/swingup] [--preset emrl]
                                     [--episodes 10] [--seed 3] [--set KEY=VALUE ...]
    python benchmarks/fingerprint.py --recorded

Run it before and after a change meant to leave every number as it was (a faster way to
compute the same thing): the printed sums, with all their digits, must be equal; two runs with
the same config and seed always give the same fingerprint. With `--recorded` it runs every
configuration of tests/data/fingerprints.json and says, for each, whether it still matches.
"""

import argparse
import json
import pathlib

import numpy as np
from threadpoolctl import threadpool_limits

import suite
from emrl import run
from emrl.agent import Agent
from emrl.config import AgentConfig
from emrl.presets import parse_overrides, preset, with_overrides

RECORDED = pathlib.Path(__file__).parents[1] / "tests" / "data" / "fingerprints.json"


def fingerprint(config: AgentConfig, seed: int, episodes: int) -> dict[str, object]:
    """Learns `episodes` episodes (no evaluation) and returns, with all their digits, each
    net's [units, sum of x~x~' statistics, sum of regressors] and each critic array's sum."""
    with threadpool_limits(limits=1):
        rng = np.random.default_rng(seed)
        env = run.make_env(config, seed)
        agent = Agent(config, env.physics.torque_limit())
        for _ in range(episodes):
            agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
    prints: dict[str, object] = {}
    for name, net in agent.nets().items():
        prints[name] = [net.n_units, repr(float(net.statistics()["xx"].sum())),
                        repr(float(net.regressors.sum()))]
    nets = tuple(f"{name}/" for name in agent.nets())
    for key, value in sorted(agent.critic.state_arrays().items()):
        if not key.startswith(nets) and key != "critic_episodes":
            prints[key] = repr(float(np.asarray(value, dtype=float).sum()))
    return prints


def config_of(key: str) -> AgentConfig:
    """The config a recorded key names: DOMAIN/TASK/PRESET, then +KEY=VALUE overrides."""
    name, *overrides = key.split("+")
    domain, task, preset_name = name.split("/")
    return with_overrides(preset(domain, task, preset_name),
                          dict(item.split("=") for item in overrides))


def recorded() -> int:
    """Runs the recorded configurations; returns how many no longer match."""
    differ = 0
    for key, entry in json.loads(RECORDED.read_text()).items():
        same = fingerprint(config_of(key), entry["seed"], entry["episodes"]) == \
            entry["fingerprint"]
        differ += not same
        print(f"{key}: {'identical' if same else 'DIFFERENT'}", flush=True)
    return differ


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="pendulum/swingup",
                        choices=[f"{d}/{t}" for d, t in suite.ALL_TASKS])
    parser.add_argument("--preset", default="emrl")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value (repeatable)")
    parser.add_argument("--recorded", action="store_true",
                        help="check every configuration of tests/data/fingerprints.json")
    args = parser.parse_args()
    if args.recorded:
        raise SystemExit(1 if recorded() else 0)
    if args.episodes < 1 or args.seed < 0:
        parser.error(f"--episodes must be >= 1 and --seed >= 0; got {args.episodes}, {args.seed}")
    domain, task = args.task.split("/")
    try:
        config = with_overrides(preset(domain, task, args.preset), parse_overrides(args.set))
    except ValueError as error:
        parser.error(str(error))
    for name, value in fingerprint(config, args.seed, args.episodes).items():
        print(f"{name}: {value}")


if __name__ == "__main__":
    main()
