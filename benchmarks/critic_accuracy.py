"""The critic against Monte-Carlo Q of a fixed policy, per variant (issue: critic accuracy).

    python benchmarks/critic_accuracy.py [--episodes 10] [--seeds 2] [--first-seed 0]
                                         [--variants a,b] [--show 1,3,5,10] [--set KEY=VALUE ...]
                                         [--decompose] [--pairs 40] [--states 40]
                                         [--test-seeds 1000,...] [--same-episodes]

Prints, per variant, after each episode: correlation and RMSE of the critic's Q with
Monte-Carlo Q at fixed test pairs (x, u), and the fraction of test states where the slope
Q(x, +umax/2) - Q(x, -umax/2) has the Monte-Carlo sign (all states, and "resolved": those
whose Monte-Carlo slope exceeds twice its standard error), with the ratio of mean slope sizes.
The test pairs and states (`--pairs`, `--states`, drawn from behaviour episodes run with each
of `--test-seeds`: 4 episodes, or as many as hold that many states; pooled) are the same for
every seed, so more seeds do not make the fractions finer; more states and more test seeds do
(40 states: about 20 resolved; a test set of 160 pairs and 160 states takes ~1 min of Monte
Carlo; `--decompose` then takes about 4x longer than the rest at 40 states, and far more on
the pooled 640: 4 seeds at one shown episode took 34 min beside other jobs, 8 seeds ran
over an hour, 2026-12-15).
With --decompose (V + model variants), at the shown episodes also the resolved sign with the
true outcome of the held action in place of the learned model ("true model"), with
Monte-Carlo V in place of the learned V ("MC V"), and with both ("both true", a check).
The behaviour's noise and the critic's replay share one generator a seed, so variants that
replay differently learn from different episodes; `--same-episodes` gives the behaviour its
own, and every variant of a seed learns from the same episodes (compare variants with it).
The protocol is in benchmarks/critic_benchmark.py.
"""

import argparse

import numpy as np

import critic_benchmark as cb
from emrl.presets import parse_overrides


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--first-seed", type=int, default=0,
                        help="the seeds are first-seed, first-seed + 1, ...")
    parser.add_argument("--variants", default=",".join(cb.VARIANTS))
    parser.add_argument("--show", default="1,3,5,10", help="episodes to print")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a config override for every variant (repeatable)")
    parser.add_argument("--decompose", action="store_true",
                        help="V + model variants: which part sets the slope's sign")
    parser.add_argument("--pairs", type=int, default=40, help="test pairs (x, u) of Q")
    parser.add_argument("--states", type=int, default=40, help="test states of the slope")
    parser.add_argument("--test-seeds", default="1000",
                        help="seeds of the test sets, pooled (comma-separated)")
    parser.add_argument("--same-episodes", action="store_true",
                        help="every variant learns from the same behaviour episodes a seed")
    args = parser.parse_args()
    if min(args.episodes, args.seeds) < 1:
        parser.error(f"--episodes and --seeds must be >= 1; got {args.episodes}, {args.seeds}")
    try:
        show = [int(e) for e in args.show.split(",") if int(e) <= args.episodes]
    except ValueError:
        parser.error(f"--show must be integers, comma-separated; got {args.show!r}")
    if min(args.pairs, args.states) < 2:
        parser.error(f"--pairs and --states must be at least 2; got {args.pairs}, {args.states}")
    try:
        test_seeds = [int(seed) for seed in args.test_seeds.split(",")]
    except ValueError:
        parser.error(f"--test-seeds must be integers, comma-separated; got {args.test_seeds!r}")
    tests_by_hold = {}
    try:
        extra = parse_overrides(args.set)
        variants = [(name, cb.variant_config({**cb.VARIANTS[name], **extra}))
                    for name in args.variants.split(",")]
    except KeyError as error:
        parser.error(f"unknown variant {error}; the variants: {', '.join(cb.VARIANTS)}")
    except ValueError as error:
        parser.error(str(error))
    without_model = [name for name, config in variants if not cb.decomposable(config)]
    if args.decompose and without_model:
        parser.error(f"--decompose needs V + model variants; not: {', '.join(without_model)}")
    print(f"behaviour: reference controller + N(0, {cb.BEHAVIOUR_NOISE}^2) noise; "
          f"{cb.MC_ROLLOUTS} Monte-Carlo rollouts per value; {args.pairs} test pairs and "
          f"{args.states} states per test seed ({args.test_seeds}); mean over {args.seeds} seeds "
          f"from {args.first_seed}")
    decomposed = ("sign_true_model", "sign_mc_value", "sign_true_both")
    print(f"{'variant':<26} {'ep':>3} {'corr':>6} {'rmse':>6} {'sign':>6} {'resolved':>8} "
          f"{'|dQ/du| ratio':>13}"
          + (f" {'true model':>10} {'MC V':>6} {'both true':>9}" if args.decompose else ""))
    for name, config in variants:
        if config.hold not in tests_by_hold:
            tests_by_hold[config.hold] = cb.pooled([
                cb.make_test_set(config, args.pairs, args.states, seed=seed)
                for seed in test_seeds])
        runs = [cb.evaluate_variant(config, args.episodes, seed=seed,
                                    tests=tests_by_hold[config.hold],
                                    decompose=tuple(show) if args.decompose else (),
                                    same_episodes=args.same_episodes)
                for seed in range(args.first_seed, args.first_seed + args.seeds)]
        for episode in show:
            mean = {key: np.mean([run[episode - 1][key] for run in runs])
                    for key in runs[0][episode - 1]}
            line = (f"{name:<26} {episode:>3} {mean['correlation']:>6.2f} {mean['rmse']:>6.2f} "
                    f"{mean['slope_sign']:>6.2f} {mean['slope_sign_resolved']:>8.2f} "
                    f"{mean['slope_ratio']:>13.2f}")
            if args.decompose:
                line += " {:>10.2f} {:>6.2f} {:>9.2f}".format(*(mean[k] for k in decomposed))
            print(line, flush=True)


if __name__ == "__main__":
    main()
