"""The suite's tasks as gymnasium environments, through Shimmy's dm_control adapter.

Importing this module registers `emrl/PendulumSwingup-v0` and `emrl/AcrobotBalance-v0`:

    import gymnasium as gym
    import suite.gym  # noqa: F401  (registers the ids)
    env = gym.make("emrl/PendulumSwingup-v0", init="mixed")

The observation is the dm_env observation flattened in its keys' order, which is also
`emrl`'s: pendulum (angle, velocity), acrobot (angles q1, q2, velocities q1dot, q2dot); angles
from the upright, wrapped to [-pi, pi). The action is the torque, a Box of the motor's limits.
An episode is truncated at the task's time limit (7 s pendulum, 10 s acrobot) and never
terminated. `reset(seed=...)` seeds the task's initial states. Keyword arguments of `make`
are the task's (`init` for the pendulum, `initial_angle` for the acrobot, `nu1`, `nu2`).
"""

from __future__ import annotations

import gymnasium
import shimmy
from gymnasium.wrappers import FlattenObservation

import suite

ENV_IDS = {("pendulum", "swingup"): "emrl/PendulumSwingup-v0",
           ("acrobot", "balance"): "emrl/AcrobotBalance-v0"}


def make(domain: str, task: str, render_mode: str | None = None,
         **task_kwargs) -> gymnasium.Env:
    """The task as a gymnasium environment with a flat observation (see the module doc)."""
    env = suite.load(domain, task, task_kwargs=task_kwargs)
    return FlattenObservation(shimmy.DmControlCompatibilityV0(env, render_mode=render_mode))


def register() -> None:
    """Registers every id of ENV_IDS with gymnasium (again is harmless)."""
    for (domain, task), env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="suite.gym:make",
                               kwargs={"domain": domain, "task": task})


register()
