"""Cost of one NGnet on-line update and one prediction, next to one raw mujoco.mj_step.

    python benchmarks/ngnet_update.py [--repeats 2000]

Critic-sized networks: N = 3 (pendulum (q, qdot, u)) and 5 (acrobot), D = 1,
M = 10, 50, 200 units. Each figure is the best of five timing rounds; the ratio to mj_step
is measured in the same run, so it holds on a noisy, shared machine.
"""

import argparse
import timeit

import mujoco
import numpy as np

from emrl.ngnet import NGnet, NGnetConfig
from suite import pendulum


def per_call(function, repeats: int) -> float:
    """Best-of-five seconds per call."""
    return min(timeit.repeat(function, number=repeats, repeat=5)) / repeats


def mj_step_cost(repeats: int, integrator=None) -> float:
    """One raw mj_step of the suite's pendulum (RK4), or with another integrator."""
    model = mujoco.MjModel.from_xml_string(pendulum.get_model())
    if integrator is not None:
        model.opt.integrator = integrator
    data = mujoco.MjData(model)
    data.qpos[0] = 0.5
    return per_call(lambda: mujoco.mj_step(model, data), repeats * 10)


def network(n_units: int, input_dim: int, rng: np.random.Generator) -> NGnet:
    net = NGnet(input_dim, 1, NGnetConfig(max_units=n_units, max_discount=0.999))
    for centre in rng.uniform(-2, 2, (n_units, input_dim)):
        net.add_unit(centre, rng.standard_normal(1), width=0.8)
    return net


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    step = mj_step_cost(args.repeats)
    euler = mj_step_cost(args.repeats, mujoco.mjtIntegrator.mjINT_EULER)
    print(f"raw mujoco.mj_step, the suite's pendulum (RK4): {step * 1e6:.2f} us; "
          f"same model with Euler: {euler * 1e6:.2f} us (ratios below are to RK4; "
          f"x{step / euler:.1f} for Euler)")
    print(f"{'N':>2} {'M':>4} {'partial_fit us':>15} {'= mj_steps':>11} {'predict us':>11} "
          f"{'= mj_steps':>11}")
    for input_dim in (3, 5):
        for n_units in (10, 50, 200):
            net = network(n_units, input_dim, rng)
            xs = rng.uniform(-2, 2, (args.repeats * 5 + 10, input_dim))
            ys = rng.standard_normal((xs.shape[0], 1))
            cursor = iter(range(xs.shape[0]))

            def update():
                i = next(cursor)
                net.partial_fit(xs[i], ys[i], manage_units=False)

            fit = per_call(update, args.repeats)
            x = xs[:1]
            predict = per_call(lambda: net.predict(x), args.repeats)
            print(f"{input_dim:>2} {n_units:>4} {fit * 1e6:>15.1f} {fit / step:>11.1f} "
                  f"{predict * 1e6:>11.1f} {predict / step:>11.1f}")


if __name__ == "__main__":
    main()
