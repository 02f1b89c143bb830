"""A learner's fingerprint: its nets' unit counts and sums after a few episodes, all digits.

    python benchmarks/fingerprint.py [--task pendulum/swingup] [--preset emrl]
                                     [--episodes 10] [--seed 3] [--set KEY=VALUE ...]
    python benchmarks/fingerprint.py --recorded | --record

Run it before and after a change meant to leave every number as it was (a faster way to
compute the same thing): the printed sums, with all their digits, must be equal; two runs with
the same config and seed always give the same fingerprint. With `--recorded` it runs every
configuration of tests/data/fingerprints.json and says, for each, whether it still matches;
`--record` writes them anew (only at a commit whose learner is the one recorded, on a new
machine kind, say: record 33).

The last bits of a run depend on the CPU's vector loops in NumPy and OpenBLAS, and 40 episodes
of a chaotic plant grow them into another run. So the script runs itself on one numeric
platform, `PLATFORM`: NumPy's AVX2 loops and OpenBLAS's Haswell kernels, which every x86-64
machine with AVX2 runs with the same instructions, an AVX-512 one included.
"""

import argparse
import json
import os
import pathlib
import sys

import numpy as np
from threadpoolctl import threadpool_limits

import suite
from emrl import run
from emrl.agent import Agent
from emrl.config import AgentConfig
from emrl.presets import parse_overrides, preset, with_overrides

RECORDED = pathlib.Path(__file__).parents[1] / "tests" / "data" / "fingerprints.json"
PLATFORM = {"NPY_ENABLE_CPU_FEATURES": "X86_V3", "OPENBLAS_CORETYPE": "Haswell"}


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


def recorded(record: bool = False) -> int:
    """Runs the recorded configurations; returns how many no longer match. With `record`,
    writes what they give instead."""
    entries, differ = json.loads(RECORDED.read_text()), 0
    for key, entry in entries.items():
        now = fingerprint(config_of(key), entry["seed"], entry["episodes"])
        same = now == entry["fingerprint"]
        differ += not same
        entry["fingerprint"] = now
        print(f"{key}: {'identical' if same else 'DIFFERENT'}", flush=True)
    if record:
        RECORDED.write_text(json.dumps(entries, indent=1) + "\n")
        print(f"wrote {RECORDED}")
    return differ


def on_platform() -> None:
    """Runs this script again on `PLATFORM` unless it already is (NumPy and OpenBLAS read it
    when they load)."""
    if any(os.environ.get(name) != value for name, value in PLATFORM.items()):
        os.execve(sys.executable, [sys.executable, __file__, *sys.argv[1:]],
                  {**os.environ, **PLATFORM})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="pendulum/swingup",
                        choices=[f"{d}/{t}" for d, t in suite.ALL_TASKS])
    parser.add_argument("--preset", default="emrl")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value (repeatable)")
    parser.add_argument("--json", action="store_true", help="print the fingerprint as JSON")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--recorded", action="store_true",
                       help="check every configuration of tests/data/fingerprints.json")
    which.add_argument("--record", action="store_true",
                       help="write every configuration of tests/data/fingerprints.json anew")
    args = parser.parse_args()
    on_platform()
    if args.recorded or args.record:
        raise SystemExit(1 if recorded(args.record) and not args.record else 0)
    if args.episodes < 1 or args.seed < 0:
        parser.error(f"--episodes must be >= 1 and --seed >= 0; got {args.episodes}, {args.seed}")
    domain, task = args.task.split("/")
    try:
        config = with_overrides(preset(domain, task, args.preset), parse_overrides(args.set))
    except ValueError as error:
        parser.error(str(error))
    prints = fingerprint(config, args.seed, args.episodes)
    if args.json:
        print(json.dumps(prints))
    else:
        for name, value in prints.items():
            print(f"{name}: {value}")


if __name__ == "__main__":
    main()
