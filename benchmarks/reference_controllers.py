"""Figures of the reference controllers quoted in the README.

    python benchmarks/reference_controllers.py [--episodes 100]
"""

import argparse

import numpy as np

import suite
from suite import controllers, rollout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()

    env = suite.load("pendulum", "swingup", task_kwargs={"init": "bottom"})
    trajectory = rollout.rollout(env, controllers.reference_policy(env))
    arrival = rollout.settle_time(trajectory, np.deg2rad(10), 0.5)
    print(f"pendulum.swingup from hanging: upright (|q| <= 10 deg, |qdot| <= 0.5) from "
          f"t = {arrival:.2f} s, return {trajectory.episode_return:.1f} over 7 s")

    env = suite.load("pendulum", "swingup", task_kwargs={"init": "uniform",
                                                         "random": np.random.RandomState(0)})
    policy = controllers.reference_policy(env)
    arrivals = [rollout.settle_time(rollout.rollout(env, policy), np.deg2rad(10), 0.5)
                for _ in range(args.episodes)]
    print(f"pendulum.swingup from {args.episodes} uniform states: upright in all: "
          f"{np.all(np.isfinite(arrivals))}, median {np.median(arrivals):.2f} s, "
          f"max {np.max(arrivals):.2f} s")

    env = suite.load("acrobot", "balance", task_kwargs={"random": np.random.RandomState(0)})
    policy = controllers.reference_policy(env)
    balanced, returns = 0, []
    for _ in range(args.episodes):
        trajectory = rollout.rollout(env, policy)
        balanced += bool(np.all(np.abs(suite.common.wrap_angle(trajectory.qpos[-200:])) <= 0.2))
        returns.append(trajectory.episode_return)
    print(f"acrobot.balance: LQR balances {balanced}/{args.episodes} initial states, "
          f"median return {np.median(returns):.1f} over 10 s")
    for domain, task in suite.ALL_TASKS:
        print(f"{domain}.{task}: the upright is unstable at {unstable_rate(domain, task):.2f} /s")


def unstable_rate(domain: str, task: str) -> float:
    """The fastest growth rate of the linearised plant at the upright, 1/s."""
    env = suite.load(domain, task)
    with env.physics.reset_context():
        env.physics.data.qpos[:] = 0.0
    n_sub_steps = int(round(env.control_timestep() / env.physics.timestep()))
    a, _ = controllers.linearize(env.physics, n_sub_steps)
    return float(np.log(np.abs(np.linalg.eigvals(a))).max() / env.control_timestep())


if __name__ == "__main__":
    main()
