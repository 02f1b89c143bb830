"""A learner's fingerprint: every net's unit count and sums, and the critic's arrays' sums.

Two runs with the same config and seed give the same fingerprint to the last digit; a change
meant to compute the same thing faster must leave it so (`tests/test_fingerprints.py`).
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from emrl import run
from emrl.agent import Agent
from emrl.config import AgentConfig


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
