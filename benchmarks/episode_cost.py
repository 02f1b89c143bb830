"""Wall time of one learning episode, split into its parts, next to raw mujoco.mj_step loops.

    python benchmarks/episode_cost.py [--warmup 30] [--episodes 5] [--tasks pendulum/swingup,...]
                                      [--preset emrl] [--set KEY=VALUE ...]

Per task, the preset's learner (with the `--set` overrides, as in `emrl train`) is trained for `--warmup` episodes (30: its networks have their units and the critic's
2000-transition buffer is full, as in the rest of a 40-episode run: the cost of the replay
grows with the buffer),
then `--episodes` more are timed, split into:
- simulation: the dm_control environment's steps inside the episode;
- actor: acting (sampling u and its log density) plus learning after the episode;
- critic: on-line learning in the episode plus replay and diagnostics after it;
- evaluation: the deterministic actor's rollouts after the episode (not learning data).
Beside them, in the same run: a raw `mujoco.mj_step` loop over as many physics steps as the
episode has, and the ratios. One core (NumPy's BLAS held to one thread, as in each worker of
`emrl reproduce`); medians over the timed episodes.
"""

import argparse
import time

import mujoco
import numpy as np
from threadpoolctl import threadpool_limits

import suite
from emrl import agent as agent_module
from emrl import run
from suite import evaluation
from emrl.agent import Agent, critic_diagnostics
from emrl.presets import parse_overrides, preset, with_overrides
from suite import rollout


class Timer:
    """Accumulates the wall time spent inside wrapped callables, by part."""

    def __init__(self):
        self.seconds = {}

    def wrap(self, part: str, function):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds[part] = self.seconds.get(part, 0.0) + time.perf_counter() - start
        return timed


def raw_step_seconds(env, steps: int) -> float:
    """Seconds of `steps` raw mj_step calls on a copy of the task's model."""
    model = env.physics.model.ptr
    data = mujoco.MjData(model)
    data.qpos[:] = 0.3
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        best = min(best, time.perf_counter() - start)
    return best


def measure(domain: str, task: str, warmup: int, episodes: int, overrides: dict[str, str],
            preset_name: str = "emrl") -> dict:
    config = with_overrides(preset(domain, task, preset_name), overrides)
    rng = np.random.default_rng(0)
    env = run.make_env(config, 0)
    eval_env = suite.load(domain, task)
    agent = Agent(config, env.physics.torque_limit())
    for _ in range(warmup):
        agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
    timer = Timer()
    env.step = timer.wrap("simulation", env.step)
    agent.act = timer.wrap("actor", agent.act)
    agent.critic_step = timer.wrap("critic", agent.critic_step)
    agent.critic.replay = timer.wrap("critic", agent.critic.replay)
    agent.actor.learn = timer.wrap("actor", agent.actor.learn)
    agent_module.critic_diagnostics = timer.wrap("critic", critic_diagnostics)
    parts = {name: [] for name in ("simulation", "critic", "actor", "other", "learning episode",
                                   "evaluation")}
    try:
        for _ in range(episodes):
            timer.seconds.clear()
            start = time.perf_counter()
            agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
            total = time.perf_counter() - start
            for name in ("simulation", "critic", "actor"):
                parts[name].append(timer.seconds.get(name, 0.0))
            parts["other"].append(total - sum(timer.seconds.values()))
            parts["learning episode"].append(total)
            start = time.perf_counter()
            evaluation.evaluate(eval_env, domain, agent.deterministic_policy)
            parts["evaluation"].append(time.perf_counter() - start)
    finally:
        agent_module.critic_diagnostics = critic_diagnostics
    control_steps = rollout.episode_steps(env)
    physics_steps = control_steps * int(round(env.control_timestep() / env.physics.timestep()))
    raw = raw_step_seconds(env, physics_steps)
    medians = {name: float(np.median(values)) for name, values in parts.items()}
    return {"medians": medians, "raw": raw, "control_steps": control_steps,
            "physics_steps": physics_steps, "seconds": control_steps * env.control_timestep(),
            "units": (agent.critic_units, agent.actor.net.n_units)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warmup", type=int, default=30)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--tasks", default="pendulum/swingup,acrobot/balance")
    parser.add_argument("--preset", default="emrl")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value (repeatable)")
    args = parser.parse_args()
    try:
        overrides, tasks = parse_overrides(args.set), suite.parse_tasks(args.tasks)
    except ValueError as error:
        parser.error(str(error))
    for domain, task in tasks:
        try:
            with threadpool_limits(1):
                result = measure(domain, task, args.warmup, args.episodes, overrides,
                                 args.preset)
        except ValueError as error:
            parser.error(str(error))
        raw, medians = result["raw"], result["medians"]
        print(f"{domain}.{task}: {result['control_steps']} control steps "
              f"({result['physics_steps']} mj_steps) a {result['seconds']:g} s episode; units "
              f"critic/actor {result['units'][0]}/{result['units'][1]}; raw mj_step loop "
              f"{raw * 1e3:.2f} ms "
              f"({raw / result['physics_steps'] * 1e6:.2f} us a step)")
        for name, seconds in medians.items():
            print(f"  {name:<17} {seconds:8.3f} s   {seconds / raw:8.0f} x the raw loop")
        learner = medians["critic"] + medians["actor"]
        per_step = learner / result["control_steps"] / (raw / result["physics_steps"])
        print(f"  learner (critic + actor) per control step: {per_step:.0f} raw mj_steps")
        rollouts = len(evaluation.initial_states(suite.load(domain, task), domain)[0])
        contained = raw * rollouts  # the raw mj_steps of the evaluation's rollouts
        print(f"  evaluation ({rollouts} rollouts): {medians['evaluation'] / contained:.2f} x "
              f"the raw mj_steps it contains")


if __name__ == "__main__":
    main()
