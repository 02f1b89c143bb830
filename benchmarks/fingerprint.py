"""A learner's fingerprint: its nets' unit counts and sums after a few episodes, all digits.

    python benchmarks/fingerprint.py [--task pendulum/swingup] [--preset emrl]
                                     [--episodes 10] [--seed 3] [--set KEY=VALUE ...]
    python benchmarks/fingerprint.py --recorded

Run it before and after a change meant to leave every number as it was (a faster way to
compute the same thing): the printed sums, with all their digits, must be equal. With
`--recorded` it runs every configuration of tests/data/fingerprints.json and says, for each,
whether it still matches.
"""

import argparse
import json
import pathlib

import suite
from emrl.fingerprint import fingerprint
from emrl.presets import parse_overrides, preset, with_overrides

RECORDED = pathlib.Path(__file__).parents[1] / "tests" / "data" / "fingerprints.json"


def recorded() -> int:
    """Runs the recorded configurations; returns how many no longer match."""
    differ = 0
    for key, entry in json.loads(RECORDED.read_text()).items():
        name, *items = key.split("+")
        domain, task, preset_name = name.split("/")
        config = with_overrides(preset(domain, task, preset_name),
                                dict(item.split("=") for item in items))
        same = fingerprint(config, entry["seed"], entry["episodes"]) == entry["fingerprint"]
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
