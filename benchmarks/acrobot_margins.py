"""How exact must a balancing policy of the acrobot be? The LQR perturbed, and fitted by NGnets.

    python benchmarks/acrobot_margins.py [--states 2000] [--iterations 20] [--seed 0]
                                         [--no-softmax]

Each policy is evaluated as the learner is, on the task's 30 fixed starts (balanced: both links
within 0.2 rad of the upright for the last 2 s of 10 s; `emrl.evaluation`):
- the LQR of suite.controllers (saturated at the torque limit), scaled by a factor, with one
  of its four gains changed by a factor, with a constant bias or white noise added to u;
- an NGnet of the actor's config (the default's, and one of a single linear unit) fitted to
  the LQR's torque by `--iterations` batch EM iterations at `--states` states that the LQR
  itself visits from the task's starts with N(0, 2^2) N m noise (its output RMSE at other such
  states beside it), with the actor's inputs (angles as (cos, sin)) and with raw angles, at
  the actor's ridge (`actor_net.ridge`, relative to each unit's covariance trace) and
  smaller ones;
- the same NGnet fitted as the soft-max actor is (`NGnet.fit_grid`, the quadrature of (18)) to
  the soft-max (14) of the LQR's own Q at those states, on the actor's grid of u and a finer
  one: Q(x, u_j) = the discounted return of u_j held for `hold` steps, then the LQR, over 3 s
  (near Q* where the LQR is near optimal). The actor's target can be no better than this
  (`--no-softmax` skips it: most of the run's ~20 min on one
  core).
If the LQR fails once one gain moves by 20%, a balancing policy must get the gains' combination
right to better than that, and an actor fitted to a soft-max target must too.
"""

import argparse
import dataclasses
import types

import numpy as np

import suite
from emrl import config as config_lib
from emrl import evaluation
from emrl.actor import SoftmaxActor
from emrl.features import StateFeatures
from emrl.ngnet import NGnet
from suite import rollout
from suite.controllers import AcrobotLQR

from diagnose_pendulum import held_q  # the script beside this one: Q of a held u, then a policy

_GAINS = ("q1", "q2", "q1dot", "q2dot")
_VISIT_STEPS = 300  # 3 s rollouts of the noisy LQR for the fit's states
_RIDGES = (1e-2, 1e-4, 1e-6)  # the actor's relative ridge (its default first), and smaller
_GRIDS = (9, 41)  # u values of the soft-max target: the actor's quadrature_points, and finer


def perturbed_policies(lqr: AcrobotLQR, rng: np.random.Generator) -> dict:
    """The LQR and its perturbations, by name."""
    umax = lqr.umax

    def linear(gain):
        return lambda observations: np.clip(-(observations @ gain.T), -umax, umax)

    policies = {"LQR": lqr.batch}
    for factor in (0.5, 0.8, 1.2, 2.0):
        policies[f"LQR x {factor:g}"] = linear(factor * lqr.gain)
    for k, name in enumerate(_GAINS):
        for factor in (0.9, 1.1, 0.8, 1.2):
            gain = lqr.gain.copy()
            gain[0, k] *= factor
            policies[f"gain of {name} x {factor:g}"] = linear(gain)
    for bias in (0.5, 2.0):
        policies[f"LQR + {bias:g} N m"] = lambda o, b=bias: np.clip(lqr.batch(o) + b, -umax, umax)
    for sigma in (1.0, 3.0):
        policies[f"LQR + N(0, {sigma:g}^2) N m"] = lambda o, s=sigma: np.clip(
            lqr.batch(o) + s * rng.standard_normal((o.shape[0], 1)), -umax, umax)
    return policies


def visited_states(env, lqr: AcrobotLQR, starts: int, rng: np.random.Generator) -> np.ndarray:
    """States (N, 4) of the LQR plus N(0, 2^2) N m noise, from the task's start distribution."""
    angle = env.task.initial_angle
    qpos0 = rng.uniform(-angle, angle, (starts, 2))

    def noisy(observations):
        return lqr.batch(observations) + 2.0 * rng.standard_normal((observations.shape[0], 1))

    out = rollout.batch_rollout(env, noisy, qpos0, np.zeros_like(qpos0), _VISIT_STEPS)
    return np.concatenate([out["qpos"][:, :-1], out["qvel"][:, :-1]], axis=2).reshape(-1, 4)


def fitted_policy(net_config, features: StateFeatures, train: np.ndarray, targets: np.ndarray,
                  iterations: int, umax: float):
    """An NGnet fitted to (features(train), targets) by batch EM; the clipped policy."""
    net = NGnet(features.dim, 1, net_config)
    inputs = features(train)
    net.produce(inputs, targets)
    net.fit(inputs, targets, n_iter=iterations, tol=0.0)
    return net, lambda observations: np.clip(net.predict(features(observations)), -umax, umax)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=2000)
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-softmax", action="store_true",
                        help="skip the fits to the soft-max of Q_LQR (the slow part)")
    args = parser.parse_args()
    if args.states < 10 or args.iterations < 1:
        parser.error("--states must be >= 10 and --iterations >= 1")
    rng = np.random.default_rng(args.seed)
    env = suite.load("acrobot", "balance")
    lqr = AcrobotLQR(env)
    print("LQR gains (N m per rad, per rad/s): "
          + ", ".join(f"{n} {g:.1f}" for n, g in zip(_GAINS, lqr.gain[0])))
    print(f"{'policy':<34} {'balanced':>9} {'return':>7}")

    def report(name, policy, extra=""):
        result = evaluation.evaluate(env, "acrobot", policy)
        balanced = int(round(result.success_fraction * evaluation.N_STATES))
        print(f"{name:<34} {balanced:>4} / {evaluation.N_STATES} {result.mean_return:>7.0f}"
              f"{extra}", flush=True)

    for name, policy in perturbed_policies(lqr, rng).items():
        report(name, policy)
    states = visited_states(env, lqr, 40, rng)
    order = rng.permutation(states.shape[0])
    train, test = states[order[:args.states]], states[order[args.states:][:1000]]
    config = config_lib.default_config("acrobot", "balance", critic="best")
    for periodic in (config.periodic_inputs, not config.periodic_inputs):
        features = StateFeatures(config.state_scale, periodic)
        inputs = "angles as (cos, sin)" if periodic else "raw angles"
        for ridge in _RIDGES:
            net_config = dataclasses.replace(config.actor_net, ridge=ridge)
            nets = {"actor NGnet": net_config,
                    "one linear unit": dataclasses.replace(net_config, init_width=100.0,
                                                           max_units=1)}
            for name, fit_config in nets.items():
                net, policy = fitted_policy(fit_config, features, train, lqr.batch(train),
                                            args.iterations, lqr.umax)
                rmse = np.sqrt(np.mean((policy(test) - lqr.batch(test)) ** 2))
                report(f"{name}, ridge {ridge:g}", policy,
                       f"   {inputs}, {net.n_units} units, RMSE {rmse:.2f} N m (LQR's std "
                       f"{lqr.batch(test).std():.2f})")
    if args.no_softmax:
        return
    features = StateFeatures(config.state_scale, config.periodic_inputs)
    inputs = features(train)
    lqr_critic = types.SimpleNamespace(  # Q_LQR by 3 s returns, where the actor reads a critic
        q_grid=lambda states, grid: held_q(env, states, grid, config.hold, config.gamma,
                                           lqr.batch))
    for points in _GRIDS:
        actor = SoftmaxActor(dataclasses.replace(config, quadrature_points=points), lqr.umax)
        grid, pi = actor.target_policy(train, lqr_critic)  # the actor's own soft-max (14)
        target = pi @ grid
        print(f"soft-max of Q_LQR on {points} u values (T = {config.temperature:g}): its mean "
              f"is {np.sqrt(np.mean((target - lqr.batch(train)[:, 0]) ** 2)):.2f} N m (RMSE) "
              "from the LQR's torque", flush=True)
        for ridge in _RIDGES:
            net = NGnet(features.dim, 1, dataclasses.replace(config.actor_net, ridge=ridge))
            net.produce(inputs, target[:, None])
            net.fit_grid(inputs, grid, pi, n_iter=args.iterations, tol=0.0)
            rmse = np.sqrt(np.mean((net.predict(inputs)[:, 0] - target) ** 2))
            report(f"  fitted as the actor, ridge {ridge:g}",
                   lambda o, net=net: np.clip(net.predict(features(o)), -lqr.umax, lqr.umax),
                   f"   {net.n_units} units, RMSE {rmse:.2f} N m to the soft-max mean")


if __name__ == "__main__":
    main()
