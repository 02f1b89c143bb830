"""Success, defined once for every learner: how a deterministic policy is judged on a task.

Pendulum swing-up: rollouts of 7 s from hanging still and from 30 fixed initial states,
q ~ U(-pi, pi), qdot ~ U(-2, 2) rad/s (seed 20001213). A rollout succeeds if |q| <= 0.2 rad
and |qdot| <= 1 rad/s for its whole last 2 s. Solved: hanging succeeds and >= 90% of the set.

Acrobot balance: 10 s rollouts from 30 fixed initial states of the task's distribution (both
angles ~ U(-0.05, 0.05) rad, still; same seed). A rollout succeeds if both links are within
0.2 rad of the upright (|q1| and |q1 + q2|) for its whole last 2 s. Solved: >= 90% succeed.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from suite import rollout
from suite.common import wrap_angle

Policy = Callable[[np.ndarray], np.ndarray]  # observation vectors (T, S) -> actions (T, 1)

EVALUATION_SEED = 20001213
N_STATES = 30
FINAL_SECONDS = 2.0
SOLVED_FRACTION = 0.9
SUCCESS_ANGLE = 0.2  # rad from the upright: the pendulum's angle, each acrobot link's
_PENDULUM_VELOCITY = 1.0


def initial_states(env, domain: str) -> tuple[np.ndarray, np.ndarray]:
    """The fixed evaluation starts (qpos, qvel); for the pendulum, hanging still comes first."""
    rng = np.random.default_rng(EVALUATION_SEED)
    if domain == "pendulum":
        qpos = np.concatenate([[-np.pi], rng.uniform(-np.pi, np.pi, N_STATES)])[:, None]
        qvel = np.concatenate([[0.0], rng.uniform(-2.0, 2.0, N_STATES)])[:, None]
    else:
        angle = env.task.initial_angle
        qpos = rng.uniform(-angle, angle, (N_STATES, 2))
        qvel = np.zeros((N_STATES, 2))
    return qpos, qvel


def rollout_success(domain: str, qpos: np.ndarray, qvel: np.ndarray, final_steps: int):
    """Per rollout (B, T + 1, n): did it stay in the success region for the final steps?"""
    angles = wrap_angle(qpos[:, -final_steps - 1:])
    if domain == "pendulum":
        inside = ((np.abs(angles[..., 0]) <= SUCCESS_ANGLE)
                  & (np.abs(qvel[:, -final_steps - 1:, 0]) <= _PENDULUM_VELOCITY))
    else:
        links = np.stack([angles[..., 0], wrap_angle(angles[..., 0] + angles[..., 1])], axis=-1)
        inside = (np.abs(links) <= SUCCESS_ANGLE).all(axis=-1)
    return inside.all(axis=1)


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """The deterministic policy's figures after one episode."""

    success_fraction: float  # over the 30 fixed starts
    hanging_success: bool  # pendulum: from hanging still (acrobot: True)
    hanging_return: float  # pendulum: return from hanging (acrobot: the first start's)
    swingup_time: float  # pendulum: time to |q| <= 0.2, |qdot| <= 1 for good (inf: never)
    mean_return: float  # over the 30 fixed starts

    @property
    def solved(self) -> bool:
        """The success definition of the module doc."""
        return self.hanging_success and self.success_fraction >= SOLVED_FRACTION


def starts_hanging(domain: str) -> bool:
    """Whether the domain's evaluation starts from hanging still first and reports the figures
    of that start (hanging success and return, swing-up time): the pendulum's."""
    return domain == "pendulum"


def _rollouts(env, domain: str, policy: Policy, qpos0: np.ndarray, qvel0: np.ndarray):
    """`policy`'s rollouts from the starts (qpos0, qvel0) over one episode, and whether each
    succeeds."""
    out = rollout.batch_rollout(env, policy, qpos0, qvel0, rollout.episode_steps(env))
    final = int(round(FINAL_SECONDS / env.control_timestep()))
    return out, rollout_success(domain, out["qpos"], out["qvel"], final)


def _trajectory(env, out: dict[str, np.ndarray], index: int) -> rollout.Trajectory:
    """Rollout `index` of a batch rollout `out` as a Trajectory."""
    times = np.arange(out["qpos"].shape[1]) * env.control_timestep()
    return rollout.Trajectory(times, out["qpos"][index], out["qvel"][index],
                              out["actions"][index], out["rewards"][index])


def evaluate(env, domain: str, policy: Callable[[np.ndarray], np.ndarray]) -> Evaluation:
    """Rolls out `policy` (a batch map from observation vectors to actions) from every start."""
    out, success = _rollouts(env, domain, policy, *initial_states(env, domain))
    returns = out["rewards"].sum(axis=1)
    if starts_hanging(domain):
        swingup = rollout.settle_time(_trajectory(env, out, 0), SUCCESS_ANGLE,
                                      _PENDULUM_VELOCITY)
        return Evaluation(float(success[1:].mean()), bool(success[0]), float(returns[0]),
                          swingup, float(returns[1:].mean()))
    return Evaluation(float(success.mean()), True, float(returns[0]), np.nan,
                      float(returns.mean()))


def shown_episode(domain: str, task: str, policy: Policy) -> tuple:
    """The environment and `policy`'s episode that a run's video and figures show: from hanging
    still (pendulum), or from the first of the fixed starts that it balances (acrobot; the
    first start if it balances none)."""
    import suite  # the package's tasks; suite/__init__ does not import this module

    env = suite.load(domain, task)
    qpos, qvel = initial_states(env, domain)
    if starts_hanging(domain):
        qpos, qvel = qpos[:1], qvel[:1]
    out, success = _rollouts(env, domain, policy, qpos, qvel)
    balanced = np.flatnonzero(success)
    return env, _trajectory(env, out, int(balanced[0]) if balanced.size else 0)
