"""The `paper` preset is the paper's algorithm as written, and the ladder spans paper -> emrl.

Checks the preset's values against Sec. III-IV, then the behaviour they stand for: lambda(t)
tends to 1 (eta(t) to 0), units are deleted, the actor's units come from the data, the weights
(20b) are not clipped, episodes start near the upright and last 7 s; then that the ladder's
rungs hold every difference between the presets once, and its bootstrap.
"""

import dataclasses

import numpy as np
import pytest
from test_agent import mixture_density, spy, trained_critic

from emrl import ladder, presets, run
from emrl.actor import SoftmaxActor
from emrl.agent import Agent
from emrl.config import NETS
from emrl.ngnet import NGnet

TASKS = [("pendulum", "swingup"), ("acrobot", "balance")]


@pytest.mark.parametrize("task", TASKS, ids="/".join)
def test_the_paper_preset_holds_the_papers_values(task):
    config = presets.preset(*task, "paper")
    assert (config.critic, config.actor, config.actor_fit, config.actor_update) == (
        "q", "softmax", "importance", "online")
    assert config.online_critic and config.hold == 1 and config.replay_batch == 1  # every step
    assert config.trace_lambda == 0 and config.replay_sweeps == 0  # target (13) alone
    assert config.actor_replay == 0  # (22) at the episode's samples
    assert config.actor_grid == 0 and config.delete_count > 0  # units produced and deleted
    assert all(getattr(config, net).max_discount == 1.0 for net in NETS)  # lambda(t) -> 1
    assert config.max_log_weight == np.inf and config.train_init == "default"
    assert config.fall_angle == 0 and not config.restarts and not config.periodic_inputs


def test_the_papers_on_line_em_forgets_nothing_in_the_end():
    net = NGnet(3, 1, presets.preset("pendulum", "swingup", "paper").ngnet("critic_net"))
    rng = np.random.default_rng(0)
    net.partial_fit(rng.uniform(-1, 1, (4000, 3)), rng.normal(size=(4000, 1)))
    # lambda(t) = 1 - (1 - a) / (a t + b) uncapped: eta(t) ~ 1 / t, not 1 - max_discount
    assert 1.0 - net._next_discount() < 1e-6
    assert 0.5 / 4000 < net.eta < 2.0 / 4000


def test_the_paper_preset_deletes_a_unit_that_holds_too_little():
    config = presets.preset("pendulum", "swingup", "paper")
    net = NGnet(3, 1, config.ngnet("critic_net"))
    net.add_unit(np.zeros(3), [0.0])
    net.add_unit(np.full(3, 5.0), [0.0], samples=0.2 * config.delete_count)  # far, starved
    net.partial_fit(np.zeros((1, 3)), [[1.0]])
    assert net.n_units == 1 and np.allclose(net.means[0], 0.0, atol=0.1)


def test_the_paper_actor_grows_its_units_from_the_data_and_weights_by_20b_unclipped():
    config = presets.preset("pendulum", "swingup", "paper")
    config = dataclasses.replace(config, temperature=0.02)  # a wide spread of (20b)
    rng = np.random.default_rng(3)
    critic = trained_critic(config, rng)
    actor = SoftmaxActor(config, 5.0)
    assert actor.net.n_units == 1
    states = rng.uniform(-1, 1, (40, 2)) * np.array([3.0, 6.0])
    draws = [actor.act(s, rng) for s in states]
    actions, log_densities = (np.array(values) for values in zip(*draws))
    direct = np.array([mixture_density(actor.net, actor.features(s)[0], u)
                       for s, u in zip(states, actions)])
    log_expected = critic.q(states, actions) / config.temperature - np.log(direct)  # (20b)
    assert np.ptp(log_expected) > 2 * 5.0  # a clip at 5 above the mean would change them
    calls = []
    spy(actor.net, calls)
    actor.learn(states, actions, log_densities, critic, rng)
    (inputs, _, weights), = calls
    scaled = states / np.array([np.pi, 8.0])  # each sample's row in the shuffled pass
    order = [int(np.argmin(np.abs(inputs - x).sum(axis=1))) for x in scaled]
    expected = np.exp(log_expected - log_expected.max())
    # (a clipped action's own density differs from its draw's: only negligible weights)
    np.testing.assert_allclose(weights[order] / weights.sum(), expected / expected.sum(),
                               rtol=1e-6, atol=1e-12)
    assert actor.net.n_units > 1  # produced at the episode's samples


def test_a_paper_episode_starts_near_the_upright_and_lasts_7_s():
    config = presets.preset("pendulum", "swingup", "paper")
    rng, env = run.training_start(config, 5)
    agent = Agent(config, env.physics.torque_limit())
    for _ in range(3):
        episode = run.run_episode(env, agent, rng)
        assert abs(episode.states[0][0]) <= 0.3 and episode.states[0][1] == 0.0
        assert len(episode.actions) == 700 and episode.time_over


@pytest.mark.parametrize("task", TASKS, ids="/".join)
def test_the_ladder_holds_every_difference_of_the_presets_once(task):
    keys = [key for _, rung in ladder.RUNGS[task] for key in rung]
    assert len(keys) == len(set(keys))
    paper = ladder.values(*task, "paper", presets.settable_keys())
    emrl = ladder.values(*task, "emrl", presets.settable_keys())
    assert {key for key in paper if paper[key] != emrl[key]} <= set(keys)
    groups, invalid = ladder.groups(*task, seeds=[1, 2], episodes=5)
    assert invalid == ([] if task[0] == "pendulum" else [
        "emrl - actor fit: not a valid config (critic value_gradient needs online_critic=false "
        "and actor_replay > 0), not run"])
    climb = [g for g in groups if g.direction == "climb"]
    assert climb[0].jobs[0].config() == presets.preset(*task, "paper")
    assert climb[-1].jobs[0].config() == presets.preset(*task, "emrl")
    below = climb[0].jobs[0].config().to_dict()
    for group in climb[1:]:  # each rung changes only its own keys
        config = group.jobs[0].config().to_dict()
        assert config != below
        below = config
    for group in groups:
        if group.direction == "descend":
            undone = dict(group.jobs[0].overrides)
            assert undone == {key: paper[key] for key in undone}
            assert group.jobs[0].config() != presets.preset(*task, "emrl")


def test_the_bootstrap_interval_covers_the_difference_and_excludes_zero_when_clear():
    same = ladder.bootstrap_difference(np.full(10, 12.0), np.full(10, 12.0), np.median)
    assert same == (0.0, 0.0, 0.0)
    rng = np.random.default_rng(0)
    slow, fast = rng.normal(30, 2, 10), rng.normal(10, 2, 10)
    middle, low, high = ladder.bootstrap_difference(slow, fast, np.median)
    assert low <= middle <= high and low > 10
    middle, low, high = ladder.bootstrap_difference(fast, fast[::-1].copy() + 0.1, np.mean)
    assert low < 0 < high


def test_emrl_ladder_runs_every_group_and_writes_its_table_and_figure(tmp_path):
    from emrl import cli

    assert cli.main(["ladder", "--tasks", "pendulum/swingup", "--seeds", "1", "--episodes",
                     "1", "--workers", "2", "--out", str(tmp_path)]) == 0
    groups, _ = ladder.groups("pendulum", "swingup", [600], 1)
    rows = [line for line in (tmp_path / "ladder.md").read_text().splitlines()
            if line.startswith("| ") and not line.startswith("| group")]
    assert [row.split(" | ")[0][2:] for row in rows] == [g.label for g in groups]
    assert (tmp_path / "ladder-pendulum-swingup.png").stat().st_size > 10_000
    assert len(list((tmp_path / "runs").iterdir())) == len({j for g in groups for j in g.jobs})
