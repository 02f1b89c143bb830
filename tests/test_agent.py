"""The actor-critic's pieces against direct computations: (13), (20b), acting, clipping."""

import dataclasses

import numpy as np
import pytest

import suite
from emrl import agent as agent_module
from emrl import run
from emrl.actor import GradientActor, SoftmaxActor
from emrl.critics import action_gradient, make_critic
from emrl.critics.common import lambda_returns
from emrl.features import StateFeatures
from emrl.ngnet import NGnet
from emrl.presets import preset, with_overrides
from suite import rollout
from suite.common import wrap_angle


def spy(net, calls):
    """Records every partial_fit, fit and fit_grid call of `net` (inputs, outputs, weight),
    then runs it (the actor's on-line and batch updates see the same samples and weights)."""
    original_partial, original_fit = net.partial_fit, net.fit

    def record(x, y, weight):
        calls.append((np.array(x, float), np.array(y, float),
                      np.broadcast_to(np.asarray(weight, float), (np.atleast_2d(x).shape[0],))))

    def partial(x, y, weight=1.0, manage_units=True, batch_size=1):
        record(x, y, weight)
        return original_partial(x, y, weight=weight, manage_units=manage_units,
                                batch_size=batch_size)

    def fit(x, y, weight=1.0, **kwargs):
        record(x, y, weight)
        return original_fit(x, y, weight=weight, **kwargs)

    def fit_grid(x, grid, weight, **kwargs):  # recorded as its T * J samples
        x, grid = np.atleast_2d(x), np.asarray(grid, float).reshape(-1, 1)
        record(np.repeat(x, grid.shape[0], axis=0), np.tile(grid, (x.shape[0], 1)),
               np.reshape(weight, -1))
        return original_grid(x, grid, weight, **kwargs)

    original_grid = net.fit_grid
    net.partial_fit, net.fit, net.fit_grid = partial, fit, fit_grid


def plain(config):
    """The config with the Q-form critic on unscaled-angle inputs, as the actor tests need."""
    return dataclasses.replace(config, critic="q", periodic_inputs=False)


def trained_critic(config, rng):
    critic = make_critic(config, 5.0)
    states = rng.uniform(-1, 1, (300, 2)) * np.array([3.0, 6.0])
    actions = rng.uniform(-5, 5, 300)
    critic.q_net.partial_fit(critic.inputs(states, actions),
                             (np.cos(states[:, :1]) + 0.2 * actions[:, None]))
    return critic


def test_q_critic_target_is_13():
    config = preset("pendulum", "swingup", "paper")
    rng = np.random.default_rng(0)
    critic = trained_critic(config, rng)
    omega = lambda states: 0.5 * np.atleast_2d(states)[:, 0]  # noqa: E731
    state, next_state = np.array([0.3, -1.0]), np.array([0.35, -0.8])
    expected = 0.7 + 0.99 * critic.q(next_state[None], omega(next_state[None]))[0]
    calls = []
    spy(critic.q_net, calls)
    critic.step(state, 1.5, 0.7, 0.99, next_state, omega)
    (inputs, targets, _), = calls
    assert targets[0, 0] == pytest.approx(expected)
    np.testing.assert_allclose(inputs[0], [0.3 / np.pi, -1.0 / 8.0, 1.5 / 5.0], rtol=1e-4)


def test_lambda_returns_by_hand():
    rewards, bootstrap, discount = np.array([1.0, 2.0, 3.0]), np.array([10.0, 20.0, 30.0]), \
        np.full(3, 0.5)
    np.testing.assert_allclose(lambda_returns(rewards, bootstrap, discount, 0.0),
                               rewards + 0.5 * bootstrap)
    monte_carlo = [1 + 0.5 * 2 + 0.25 * 3 + 0.125 * 30, 2 + 0.5 * 3 + 0.25 * 30, 3 + 0.5 * 30]
    np.testing.assert_allclose(lambda_returns(rewards, bootstrap, discount, 1.0), monte_carlo)
    half = lambda_returns(rewards, bootstrap, discount, 0.5)
    g2 = 3 + 0.5 * 30
    g1 = 2 + 0.5 * (0.5 * 20 + 0.5 * g2)
    g0 = 1 + 0.5 * (0.5 * 10 + 0.5 * g1)
    np.testing.assert_allclose(half, [g0, g1, g2])


def test_lambda_returns_are_the_recursion_on_numpy_arrays_to_the_bit():
    rng = np.random.default_rng(0)
    rewards, bootstrap = rng.uniform(0.0, 1.0, 700), rng.uniform(-5.0, 50.0, 700)
    discount = np.full(700, 0.99)
    trace_lambda = np.where(rng.random(700) < 0.02, 0.0, 0.95 ** 0.1)  # with cuts
    expected, following = np.empty(700), bootstrap[-1]
    for j in range(699, -1, -1):  # the recursion element by element, on NumPy's scalars
        following = rewards[j] + discount[j] * ((1 - trace_lambda[j]) * bootstrap[j]
                                                + trace_lambda[j] * following)
        expected[j] = following
    np.testing.assert_array_equal(lambda_returns(rewards, bootstrap, discount, trace_lambda),
                                  expected)


def mixture_density(net, x, u):
    """P(u | x) of an NGnet computed directly from its parameters."""
    xt = np.append(x, 1.0)
    diff = x - net.means
    precision = np.linalg.inv(net.covariances)
    maha = np.einsum("mi,mij,mj->m", diff, precision, diff)
    gauss = np.exp(-0.5 * maha) / np.sqrt(np.linalg.det(2 * np.pi * net.covariances))
    weights = gauss / gauss.sum()
    means = net.regressors[:, 0, :] @ xt
    normal = np.exp(-0.5 * (u - means) ** 2 / net.variances) / np.sqrt(2 * np.pi * net.variances)
    return weights @ normal


def test_actor_importance_weights_are_20b():
    config = dataclasses.replace(plain(preset("pendulum", "swingup")),
                                 actor_fit="importance", actor_replay=0, max_log_weight=50.0,
                                 actor_grid=0,
                                 temperature=2.0)
    rng = np.random.default_rng(1)
    critic = trained_critic(config, rng)
    actor = SoftmaxActor(config, 5.0)
    actor.net.add_unit([0.5, 0.5], [1.0], width=0.5, variance=2.0)
    states = rng.uniform(-1, 1, (6, 2)) * np.array([3.0, 6.0])
    draws = [actor.act(s, rng) for s in states]
    actions = np.array([u for u, _ in draws])
    log_densities = np.array([logp for _, logp in draws])
    direct = np.array([mixture_density(actor.net, actor.features(s)[0], u)
                       for s, u in zip(states, actions)])
    np.testing.assert_allclose(np.exp(log_densities), direct, rtol=1e-6)
    calls = []
    spy(actor.net, calls)
    actor.learn(states, actions, log_densities, critic, rng)
    (inputs, outputs, weights), = calls
    expected = np.exp(critic.q(states, actions) / config.temperature) / direct  # (20b)
    order = [int(np.argmin(np.abs(inputs[:, 0] - s[0] / np.pi))) for s in states]
    np.testing.assert_allclose(weights[order] / weights.sum(), expected / expected.sum(),
                               rtol=1e-6)


def test_quadrature_weights_are_the_normalised_softmax_per_state():
    config = dataclasses.replace(plain(preset("pendulum", "swingup")),
                                 quadrature_points=5, actor_grid=0)
    rng = np.random.default_rng(2)
    critic = trained_critic(config, rng)
    actor = SoftmaxActor(config, 5.0)
    states = np.array([[0.5, 1.0], [-2.0, 3.0]])
    calls = []
    spy(actor.net, calls)
    actor.learn(states, np.zeros(2), np.zeros(2), critic, rng)
    (inputs, outputs, weights), = calls
    grid = np.linspace(-5, 5, 5)
    for state in states:
        rows = np.flatnonzero(np.isclose(inputs[:, 0], state[0] / np.pi))
        q = critic.q(np.tile(state, (5, 1)), grid)
        pi = np.exp((q - q.max()) / config.temperature)
        by_action = dict(zip(outputs[rows, 0].round(6), weights[rows]))
        np.testing.assert_allclose([by_action[round(u, 6)] for u in grid], pi / pi.sum(),
                                   rtol=1e-9)


def test_acting_samples_from_the_actor_and_clips():
    config = dataclasses.replace(plain(preset("pendulum", "swingup")), actor_grid=0,
                                 initial_exploration=0.5)
    actor = SoftmaxActor(config, 5.0)
    actor.net.add_unit([0.2, 0.0], [1.5], width=0.3, variance=0.09)
    state = np.array([0.3, 0.5])
    rng = np.random.default_rng(3)
    draws = np.array([actor.act(state, rng)[0] for _ in range(20_000)])
    x = actor.features(state)[0]
    weights = np.exp(actor.net.log_unit_weights(x))[0]
    unit_means = actor.net.regressors[:, 0, :] @ np.append(x, 1.0)
    mean = weights @ unit_means
    variance = weights @ (actor.net.variances + unit_means**2) - mean**2
    assert draws.mean() == pytest.approx(mean, abs=4 * np.sqrt(variance / draws.size))
    assert draws.var() == pytest.approx(variance, rel=0.05)
    assert actor.deterministic(state[None])[0] == pytest.approx(actor.net.predict(x)[0, 0])
    assert actor.deterministic(state[None])[0] == pytest.approx(mean)
    loud = SoftmaxActor(dataclasses.replace(config, initial_exploration=50.0), 5.0)
    draws = np.array([loud.act(state, rng)[0] for _ in range(500)])
    assert np.all(np.abs(draws) <= 5.0) and np.any(np.abs(draws) == 5.0)
    loud.net.add_unit([0.3 / np.pi, 0.5 / 8], [40.0], width=0.01)
    assert loud.deterministic(state[None])[0] == 5.0


def test_gradient_actors_online_pass_moves_toward_higher_q():
    config = dataclasses.replace(plain(preset("pendulum", "swingup", "previous")),
                                 actor_grid=0, actor_update="online")
    rng = np.random.default_rng(4)
    critic = trained_critic(config, rng)  # Q rises with u everywhere
    actor = GradientActor(config, 5.0)
    states = rng.uniform(-1, 1, (200, 2)) * np.array([3.0, 6.0])
    before = actor.deterministic(states).mean()
    actor.learn(states, np.zeros(200), np.zeros(200), critic, rng)
    assert actor.deterministic(states).mean() > before + 0.1


def test_gradient_actors_batch_update_fits_its_q_ascent_targets():
    config = dataclasses.replace(plain(preset("pendulum", "swingup", "previous")),
                                 actor_grid=0, actor_update="batch", actor_iterations=20,
                                 actor_anchor=0.0, actor_memory=0.0)
    rng = np.random.default_rng(4)
    critic = trained_critic(config, rng)
    actor = GradientActor(config, 5.0)
    states = rng.uniform(-1, 1, (200, 2)) * np.array([3.0, 6.0])
    before = actor.deterministic(states)
    targets = np.clip(before + config.gradient_step * action_gradient(critic, states, before, 5.0),
                      -5.0, 5.0)
    actor.learn(states, np.zeros(200), np.zeros(200), critic, rng)
    after = actor.deterministic(states)
    assert np.abs(after - targets).mean() < 0.02 * np.abs(targets - before).mean()  # on-line: 0.05


def test_config_overrides_and_validation():
    config = preset("pendulum", "swingup")
    changed = with_overrides(config, {"temperature": "0.3", "critic_net.ridge": "0.05",
                                      "critic": "q"})
    assert changed.temperature == 0.3 and changed.critic_net.ridge == 0.05
    assert changed.critic == "q"
    with pytest.raises(ValueError, match="critic must be one of q, v_model, value_gradient"):
        with_overrides(config, {"critic": "best"})
    with pytest.raises(ValueError, match="unknown config key 'temprature'"):
        with_overrides(config, {"temprature": "1"})
    with pytest.raises(ValueError, match="gamma"):
        with_overrides(config, {"gamma": "1.5"})
    with pytest.raises(ValueError, match="critic_net: NGnetConfig.ridge"):
        with_overrides(config, {"critic_net.ridge": "-1"})
    with pytest.raises(ValueError, match="gradient_noise is out of range"):
        with_overrides(config, {"gradient_noise": "0"})  # its log density would be NaN


def test_model_critic_learns_the_held_action_outcome_and_q_is_r_plus_v():
    config = dataclasses.replace(preset("pendulum", "swingup"), replay_sweeps=3)
    critic = make_critic(config, 5.0)
    assert set(critic.nets()) == {"critic_v", "critic_model"}
    env = suite.load("pendulum", "swingup", task_kwargs={"random": np.random.RandomState(0)})
    rng = np.random.default_rng(0)
    for _ in range(4):  # random held torques from the task's starts
        episode = run.run_episode(env, _RandomActor(config, rng), rng)
        critic.replay([episode.arrays()], lambda s: np.zeros(len(s)), rng)
    states = critic.buffer.data[:200, :2]
    actions = rng.uniform(-5, 5, 200)
    truth = rollout.batch_rollout(env, lambda obs: np.full((200, 1), 0.0) + actions[:, None],
                                  states[:, :1], states[:, 1:], config.hold)
    reward, predicted = critic.predict_outcome(states, actions)
    true_next = np.stack([wrap_angle(truth["qpos"][:, -1, 0]), truth["qvel"][:, -1, 0]], 1)
    velocity_change = np.abs(true_next[:, 1] - states[:, 1])
    error = np.abs(wrap_angle(predicted[:, 0] - true_next[:, 0]))
    assert np.median(error) < 0.02 and np.median(np.abs(predicted[:, 1] - true_next[:, 1])) < \
        0.2 * np.median(velocity_change)
    true_reward = truth["rewards"] @ config.gamma ** np.arange(config.hold)
    assert np.median(np.abs(reward - true_reward)) < 0.1 * np.std(true_reward)
    q = critic.q(states, actions)
    np.testing.assert_allclose(q, reward + config.gamma**config.hold * critic.value(predicted))


def test_model_action_width_is_the_model_units_width_in_u():
    config = preset("pendulum", "swingup")
    for width, expected in ((config.model_action_width, (0.25, 0.25, 0.25, 2.0)),
                            (0.0, (0.25,) * 4)):  # 0: model_net.init_width in u too
        critic = make_critic(dataclasses.replace(config, model_action_width=width), 5.0)
        critic.model_net.add_unit(np.zeros(4), np.zeros(3))
        covariance = critic.model_net.covariances[0]
        np.testing.assert_allclose(covariance, np.diag(np.square(expected)), atol=2e-3)  # ridge
        critic.v.net.add_unit(np.zeros(3), [0.0])  # V's units keep critic_net's widths
        np.testing.assert_allclose(critic.v.net.covariances[0], 0.0625 * np.eye(3), atol=2e-3)
    with pytest.raises(ValueError, match="model_action_width"):
        with_overrides(config, {"model_action_width": "-1"})


def replay_two_episodes(config, seed: int, check) -> list[int]:
    """A fresh critic of `config` replays two episodes of `_RandomActor`; `check(critic,
    lengths, x, y, batch_size)` sees each V `partial_fit` call first, `lengths` holding the
    decision steps of the episodes run so far. Returns those lengths."""
    critic = make_critic(config, 5.0)
    env = suite.load("pendulum", "swingup", task_kwargs={"random": np.random.RandomState(seed)})
    rng = np.random.default_rng(seed)
    original = critic.v.net.partial_fit
    lengths = []

    def checking(x, y, weight=1.0, manage_units=True, batch_size=1):
        check(critic, lengths, x, y, batch_size)
        return original(x, y, weight=weight, manage_units=manage_units, batch_size=batch_size)

    critic.v.net.partial_fit = checking
    for _ in range(2):
        data = run.run_episode(env, _RandomActor(config, rng), rng).arrays()
        lengths.append(data["rewards"].size)
        critic.replay([data], lambda states: np.zeros(len(states)), rng)
    return lengths


def test_value_replay_fits_v_over_the_buffer_toward_one_step_targets():
    config = with_overrides(preset("pendulum", "swingup"), {"value_replay": "2"})
    checked = []

    def check(critic, lengths, x, y, batch_size):
        s = critic.inputs.state_scale.size
        if len(x) == len(critic.buffer.data):  # a pass over the buffer: targets with V as it is now
            buffer = critic.buffer.data
            targets = buffer[:, s + 1] + buffer[:, s + 2] * critic.value(buffer[:, s + 3:])
            order = np.lexsort(np.asarray(x).T)
            expected = critic.inputs.features(buffer[:, :s])
            np.testing.assert_array_equal(np.asarray(x)[order], expected[np.lexsort(expected.T)])
            np.testing.assert_allclose(np.sort(np.ravel(y)), np.sort(targets), rtol=1e-12)
            checked.append(batch_size)

    replay_two_episodes(config, 2, check)
    assert checked == [config.replay_batch] * 4  # two passes an episode
    with pytest.raises(ValueError, match="value_replay"):
        dataclasses.replace(config, value_replay=-1)


def test_late_ridge_sets_the_critics_ridge_from_the_replay_after_its_episode_and_is_saved():
    config = with_overrides(preset("pendulum", "swingup"),
                            {"late_ridge": "1e-3", "late_ridge_episode": "1"})
    ridges = []

    def check(critic, lengths, x, y, batch_size):
        ridges.append((len(lengths), critic.v.net.config.ridge))

    replay_two_episodes(config, 3, check)
    assert {ridge for episode, ridge in ridges if episode == 1} == {1e-2}
    assert {ridge for episode, ridge in ridges if episode == 2} == {1e-3}
    env = suite.load("pendulum", "swingup", task_kwargs={"random": np.random.RandomState(3)})
    rng = np.random.default_rng(3)

    def replayed_twice(critic):
        for _ in range(2):
            critic.replay([run.run_episode(env, _RandomActor(config, rng), rng).arrays()],
                          lambda states: np.zeros(len(states)), rng)
        return critic

    critic = replayed_twice(make_critic(config, 5.0))
    fresh = NGnet.from_state_dict(critic.v.net.state_dict())  # every unit solved anew
    states = critic.inputs.features(critic.buffer.data[:, :2])
    np.testing.assert_array_equal(fresh.predict(states), critic.v.net.predict(states))
    assert fresh.config.ridge == 1e-3
    loaded = make_critic(config, 5.0)
    loaded.load_state_arrays(critic.state_arrays())
    assert loaded.episodes == 2
    q_form = with_overrides(config, {"critic": "q"})
    critic = replayed_twice(make_critic(q_form, 5.0))
    assert critic.q_net.config.ridge == 1e-3  # the Q form's critic_net
    with pytest.raises(ValueError, match="late_ridge is for the NGnet critics"):
        dataclasses.replace(preset("acrobot", "balance"), late_ridge=1e-3)


class _RandomActor:
    """Uniform random torques, held: what run_episode needs of an agent."""

    def __init__(self, config, rng):
        self.config, self.rng = config, rng

    def act(self, state, rng):
        return float(rng.uniform(-5, 5)), 0.0

    def critic_step(self, *args):
        pass


def test_periodic_features_join_the_two_sides_of_the_wrap():
    features = StateFeatures((np.pi, 8.0), periodic=True)
    either_side = features(np.array([[np.pi - 1e-3, 0.5], [-np.pi + 1e-3, 0.5]]))
    assert features.dim == 3 and np.abs(either_side[0] - either_side[1]).max() < 1e-3
    np.testing.assert_allclose(features(np.array([0.0, 4.0])), [[1 / np.pi, 0.0, 0.5]])
    plain = StateFeatures((np.pi, 8.0), periodic=False)
    assert plain.dim == 2 and np.abs(plain(np.array([[np.pi, 0.0]]))
                                     - plain(np.array([[-np.pi, 0.0]]))).max() == 2.0
    grid = features.grid(5)
    assert grid.shape == (25, 3) and len({tuple(np.round(g, 9)) for g in grid}) == 25


def test_a_fall_ends_the_training_episode_as_terminal():
    config = dataclasses.replace(preset("acrobot", "balance"), critic="v_model",
                                 fall_angle=0.3)
    env = suite.load("acrobot", "balance", task_kwargs={"random": np.random.RandomState(0)})
    rng = np.random.default_rng(0)
    episode = run.run_episode(env, _RandomActor(config, rng), rng)
    data = episode.arrays()
    angles = data["step_states"][:, :2]
    assert episode.terminal and np.abs(angles[-1]).max() > 0.3
    assert np.abs(angles[:-1]).max() <= 0.3  # it stops at the first fallen state
    assert data["discounts"][-1] == 0.0 and np.all(data["discounts"][:-1] > 0)
    critic = make_critic(config, 20.0)
    critic.v.net.add_unit(np.zeros(critic.inputs.features.dim), [5.0], width=10.0)
    values = critic.value(data["step_states"])
    assert values[-1] == 0.0 and np.all(values[:-1] != 0.0)


def _pendulum_learner(seed: int, **changes):
    """The pendulum's default config with `changes`, its environment, an agent and a
    generator, the environment and the generator seeded with `seed`."""
    config = dataclasses.replace(preset("pendulum", "swingup"), **changes)
    env = suite.load("pendulum", "swingup", task_kwargs={"random": np.random.RandomState(seed)})
    return config, env, agent_module.Agent(config, 5.0), np.random.default_rng(seed)


def test_actor_replay_fits_the_last_buffer_states_and_the_model_replays_the_buffer():
    config, env, agent, rng = _pendulum_learner(
        0, actor_replay=100, model_samples=420, model_batch=30, mirror=False,
        replay_sweeps=1, quadrature_points=5)
    for _ in range(2):  # 140 decision transitions in the buffer
        agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
    episode = run.run_episode(env, agent, rng)
    actor_calls, model_calls, batches = [], [], []
    spy(agent.actor.net, actor_calls)
    spy(agent.critic.model_net, model_calls)
    original = agent.critic.model_net.partial_fit
    agent.critic.model_net.partial_fit = lambda *a, **k: (batches.append(k["batch_size"]),
                                                          original(*a, **k))[1]
    agent.learn_episode([episode], rng)
    assert agent.critic.buffer.data.shape[0] == 210
    assert len(model_calls) == 2 and batches == [30, 30]
    expected = agent.critic.inputs(agent.critic.buffer.data[:, :2], agent.critic.buffer.data[:, 2])
    for inputs, _, _ in model_calls:  # each sweep: the whole buffer, shuffled
        np.testing.assert_allclose(np.sort(inputs, axis=0), np.sort(expected, axis=0))
    (inputs, _, weights), = actor_calls
    last = agent.actor.features(agent.critic.buffer.data[-100:, :2])
    assert inputs.shape[0] == 100 * 5
    np.testing.assert_allclose(np.sort(inputs, axis=0), np.sort(np.repeat(last, 5, 0), axis=0))
    np.testing.assert_allclose(weights.sum(), 100.0)  # normalised per state
    with pytest.raises(ValueError, match="actor_replay needs actor_fit=quadrature"):
        dataclasses.replace(config, actor_fit="importance")
    for key in ("model_samples", "model_batch", "actor_replay", "actor_states",
                "late_ridge_episode"):
        with pytest.raises(ValueError, match=key):
            with_overrides(config, {key: "-1"})


def test_model_samples_sets_the_model_passes_while_the_buffer_is_small():
    config, env, agent, rng = _pendulum_learner(
        1, model_samples=300, mirror=False, replay_sweeps=1, value_replay=0, actor_replay=50,
        quadrature_points=3)
    passes = []
    for _ in range(4):  # 70, 140, 210, 280 transitions: ceil(300 / size) passes
        episode, calls = run.run_episode(env, agent, rng), []
        spy(agent.critic.model_net, calls)  # the replay's calls, not the on-line steps'
        agent.learn_episode([episode], rng)
        del (agent.critic.model_net.partial_fit, agent.critic.model_net.fit,
             agent.critic.model_net.fit_grid)
        assert {len(inputs) for inputs, _, _ in calls} == {agent.critic.buffer.data.shape[0]}
        passes.append(len(calls))
    assert passes == [5, 3, 2, 2]
    with pytest.raises(ValueError, match="model_samples"):
        dataclasses.replace(config, model_samples=-1)


def _second_actor_fit(**changes):
    """A pendulum learner (buffer of 100, quadrature of 5) after one episode; the samples and
    weights of the actor's fit after its second, and the buffer then."""
    config, env, agent, rng = _pendulum_learner(
        0, actor_replay=100, replay_sweeps=1, quadrature_points=5,
        **{"mirror": False, **changes})
    agent.learn_episode(run.run_learning_episode(env, agent, rng), rng)
    episode = run.run_episode(env, agent, rng)
    calls = []
    spy(agent.actor.net, calls)
    agent.learn_episode([episode], rng)
    (inputs, _, weights), = calls
    return inputs, weights, agent


def test_actor_states_draws_that_many_distinct_buffer_states_each_standing_for_the_rest():
    inputs, weights, agent = _second_actor_fit(actor_states=30)
    states = np.unique(inputs, axis=0)
    last = agent.actor.features(agent.critic.buffer.data[-100:, :2])
    assert inputs.shape[0] == 30 * 5 and states.shape[0] == 30
    assert all(np.isclose(last, row).all(axis=1).any() for row in states)
    np.testing.assert_allclose(weights.reshape(30, 5).sum(axis=1), 100 / 30)  # pi x 100/30


class SineCritic:
    """A stand-in critic whose Q(x, u) = -(u - 3 sin q)^2 peaks at u = 3 sin q."""

    @staticmethod
    def q(states, actions):
        return -(np.reshape(actions, -1) - 3.0 * np.sin(np.atleast_2d(states)[:, 0])) ** 2


def test_batch_actor_update_fits_the_softmax_target_mean_at_the_states():
    """actor_update=batch: weighted batch EM over the quadrature samples (18), anchored; the
    actor then follows its target closely, where one on-line pass lags behind it."""
    config = dataclasses.replace(plain(preset("pendulum", "swingup")), temperature=0.5,
                                 actor_grid=0)  # one wide unit, then production
    rng = np.random.default_rng(7)
    states = rng.uniform(-1, 1, (600, 2)) * np.array([3.0, 6.0])
    grid, pi = SoftmaxActor(config, 5.0).target_policy(states, SineCritic())
    wanted = pi @ grid
    errors = {}
    for update in ("online", "batch"):
        actor = SoftmaxActor(dataclasses.replace(config, actor_update=update), 5.0)
        units = actor.net.n_units
        actor.learn(states, None, None, SineCritic(), rng)
        errors[update] = np.sqrt(np.mean((actor.deterministic(states) - wanted) ** 2))
        assert actor.net.n_units > units + 20
    assert errors["batch"] < 0.5 < errors["online"]
    with pytest.raises(ValueError, match="actor_update"):
        with_overrides(config, {"actor_update": "sometimes"})
    for key in ("actor_iterations", "actor_anchor"):
        with pytest.raises(ValueError, match=key):
            with_overrides(config, {key: "-1"})


def test_restarts_fill_the_episodes_time_with_fresh_starts_after_each_fall():
    config = dataclasses.replace(preset("acrobot", "balance"), critic="v_model",
                                 fall_angle=0.3, restarts=True)
    env = suite.load("acrobot", "balance", task_kwargs={"random": np.random.RandomState(0)})
    rng = np.random.default_rng(0)
    episodes = run.run_learning_episode(env, _RandomActor(config, rng), rng)
    assert len(episodes) > 2
    assert sum(len(e.step_rewards) for e in episodes) == rollout.episode_steps(env)
    assert all(e.terminal and not e.time_over for e in episodes[:-1])
    assert episodes[-1].time_over
    starts = np.array([e.states[0] for e in episodes])  # the task's starts: near up, still
    assert np.abs(starts[:, :2]).max() <= 0.05 and not starts[:, 2:].any()
    assert len(np.unique(starts, axis=0)) == len(episodes)
    single = dataclasses.replace(config, restarts=False)
    assert len(run.run_learning_episode(env, _RandomActor(single, rng), rng)) == 1
    with pytest.raises(ValueError, match="restarts needs fall_angle"):
        dataclasses.replace(config, fall_angle=0.0)


def test_replay_of_several_trajectories_cuts_the_lambda_returns_between_them():
    config = dataclasses.replace(preset("pendulum", "swingup"), mirror=False)
    env = suite.load("pendulum", "swingup", task_kwargs={"random": np.random.RandomState(3)})
    rng = np.random.default_rng(3)
    data = [run.run_episode(env, _RandomActor(config, rng), rng).arrays() for _ in range(2)]
    critic = make_critic(config, 5.0)
    critic.v.net.add_unit(np.zeros(critic.inputs.features.dim), [5.0], width=10.0)
    step_lambda = config.trace_lambda ** (1 / config.hold)
    expected = [lambda_returns(d["step_rewards"], critic.value(d["step_states"][1:]),
                               np.full(d["step_rewards"].size, config.gamma), step_lambda)
                for d in data]
    joined = lambda_returns(np.concatenate([d["step_rewards"] for d in data]),
                            critic.value(np.concatenate([d["step_states"][1:] for d in data])),
                            np.full(sum(d["step_rewards"].size for d in data), config.gamma),
                            step_lambda)
    calls = []
    spy(critic.v.net, calls)
    critic.replay(data, lambda s: np.zeros(len(s)), rng)
    targets = np.sort(calls[0][1].ravel())  # the first pass over the episode's control steps
    np.testing.assert_allclose(targets, np.sort(np.concatenate(expected)), rtol=1e-12)
    assert not np.allclose(targets, np.sort(joined))
    assert critic.buffer.data.shape[0] == sum(d["actions"].size for d in data)


def test_mirror_replays_and_keeps_each_trajectory_and_its_reflection_through_the_upright():
    """With `mirror` the buffer holds every transition twice, the second time with its states,
    action and next state negated and its reward and discount as they were, and V's pass over
    the episode takes the reflected control steps too."""
    config = preset("pendulum", "swingup")
    assert config.mirror
    env = suite.load("pendulum", "swingup", task_kwargs={"random": np.random.RandomState(4)})
    rng = np.random.default_rng(4)
    data = [run.run_episode(env, _RandomActor(config, rng), rng).arrays()]
    critic = make_critic(config, 5.0)
    calls = []
    spy(critic.v.net, calls)
    critic.replay(data, lambda s: np.zeros(len(s)), rng)
    decisions = data[0]["actions"].size
    assert critic.buffer.data.shape[0] == 2 * decisions
    states, actions, rewards, discounts, next_states = critic.buffer.columns()
    np.testing.assert_array_equal(states[:decisions], data[0]["states"][:-1])
    for negated in (states, actions, next_states):
        np.testing.assert_array_equal(negated[decisions:], -negated[:decisions])
    for kept in (rewards, discounts):
        np.testing.assert_array_equal(kept[decisions:], kept[:decisions])
    steps = data[0]["step_states"][:-1]
    inputs = np.sort(calls[0][0], axis=0)  # the first pass over the episode's control steps
    np.testing.assert_array_equal(
        inputs, np.sort(critic.inputs.features(np.concatenate([steps, -steps])), axis=0))
    with pytest.raises(ValueError, match="mirror is for the NGnet critics"):
        dataclasses.replace(preset("acrobot", "balance"), mirror=True)


def test_critic_diagnostics_pool_the_first_half_of_every_trajectory():
    class LinearCritic:  # Q(x, u) = x_0 + u, to read the diagnostics against
        def q(self, states, actions):
            return states[:, 0] + actions

    rng = np.random.default_rng(0)
    trajectories = []
    for decisions in (6, 3):
        trajectories.append({"states": rng.normal(size=(decisions + 1, 2)),
                             "actions": rng.normal(size=decisions),
                             "rewards": rng.uniform(size=decisions),
                             "discounts": np.full(decisions, 0.9)})
    q, returns = [], []
    for data in trajectories:  # the first ceil(T/2) decisions of each: 3 and 2
        half = -(-data["actions"].size // 2)
        q.append(data["states"][:half, 0] + data["actions"][:half])
        returns.append(lambda_returns(data["rewards"], np.zeros(data["rewards"].size),
                                      data["discounts"], 1.0)[:half])
    q, returns = np.concatenate(q), np.concatenate(returns)
    diagnostics = agent_module.critic_diagnostics(LinearCritic(), trajectories)
    assert q.size == 5
    assert diagnostics["critic_mc_correlation"] == pytest.approx(np.corrcoef(q, returns)[0, 1])
    assert diagnostics["critic_mc_rmse"] == pytest.approx(np.sqrt(np.mean((q - returns) ** 2)))
    alone = agent_module.critic_diagnostics(LinearCritic(), trajectories[:1])
    assert alone["critic_mc_rmse"] != pytest.approx(diagnostics["critic_mc_rmse"])


@pytest.mark.parametrize("actor_class", [SoftmaxActor, GradientActor])
def test_an_actor_state_counted_twice_fits_as_that_state_given_twice(actor_class):
    config = dataclasses.replace(plain(preset("pendulum", "swingup")), temperature=0.5,
                                 actor_grid=0, actor_update="batch")
    states = np.random.default_rng(3).uniform(-1, 1, (200, 2)) * np.array([3.0, 6.0])
    actors = [actor_class(config, 5.0) for _ in range(2)]
    actors[0].learn(states, None, None, SineCritic(), np.random.default_rng(0), 2.0)
    actors[1].learn(np.repeat(states, 2, axis=0), None, None, SineCritic(),
                    np.random.default_rng(0))
    assert actors[0].net.n_units == actors[1].net.n_units > 1
    np.testing.assert_allclose(actors[0].deterministic(states), actors[1].deterministic(states),
                               atol=1e-9)
    once = actor_class(config, 5.0)
    once.learn(states, None, None, SineCritic(), np.random.default_rng(0))
    assert np.abs(once.deterministic(states) - actors[0].deterministic(states)).max() > 1e-3


def _two_unit_agent(late_candidates: int) -> agent_module.Agent:
    """A deterministic=critic agent whose actor is two units at the origin's features: a wide
    one predicting -4 and a narrow one predicting +4.8."""
    config = dataclasses.replace(plain(preset("pendulum", "swingup")), actor_grid=0,
                                 deterministic="critic", late_candidates=late_candidates)
    agent = agent_module.Agent(config, 5.0)
    net = agent.actor.net
    net.remove_units(np.zeros(1, bool))
    x = agent.actor.features(np.zeros(2))[0]
    net.add_unit(x, [-4.0], width=0.3)
    net.add_unit(x, [4.8], width=0.2)
    return agent


def test_the_critic_omega_is_the_candidate_of_highest_q():
    """With deterministic=critic, Omega(x) is the output, among the actor's CANDIDATES
    heaviest units', of highest Q(x, u): at the centre of a wide unit predicting -4 and a
    narrow one predicting +4.8, the critic's peak decides between them, where the mean lies
    between; the gradient actor refuses it."""
    agent = _two_unit_agent(late_candidates=0)
    agent.critic = SineCritic()  # Q peaks at u = 3 sin q
    states = np.array([[1.2, 0.0], [-1.2, 0.0], [0.1, 0.0]])
    np.testing.assert_array_equal(agent.omega(states), [4.8, -4.0, -4.0])
    candidates = agent.actor.candidates(states)
    assert candidates.shape == (3, 2) and set(candidates[0]) == {-4.0, 4.8}
    assert -4.0 < agent.actor.deterministic(states[:1])[0] < 4.8  # the mean
    with pytest.raises(ValueError, match="deterministic other than mean is for the soft-max actor"):
        dataclasses.replace(preset("pendulum", "swingup", "previous"), deterministic="critic")


class _PreferringCritic:
    """A stand-in critic whose Q(x, u) is 1 at u = `preferred` and 0 elsewhere."""

    def __init__(self, preferred: float, episodes: int):
        self.preferred, self.episodes = preferred, episodes

    def q(self, states, actions):
        return np.where(np.reshape(actions, -1) == self.preferred, 1.0, 0.0)


def test_the_late_omega_compares_only_the_heaviest_units_once_late_candidates_apply():
    """With late_candidates = 1, once the critic has replayed more than late_ridge_episode
    episodes, Omega(x) is the heaviest unit's output however Q prefers the lighter one's;
    before then, or with late_candidates = 0, Q decides among both; deterministic=mean
    ignores it. It needs an NGnet critic."""
    states = np.zeros((1, 2))
    for late_candidates in (0, 1):
        agent = _two_unit_agent(late_candidates)
        heavy, light = agent.actor.candidates(states)[0]
        assert agent.actor.candidates(states, 1)[0].tolist() == [heavy]
        for episodes in (agent.config.late_ridge_episode, agent.config.late_ridge_episode + 1):
            agent.critic = _PreferringCritic(light, episodes)
            late = late_candidates and episodes > agent.config.late_ridge_episode
            assert agent.omega(states)[0] == (heavy if late else light)
    agent.config = dataclasses.replace(agent.config, deterministic="mean")
    np.testing.assert_array_equal(agent.omega(states), agent.actor.deterministic(states))
    with pytest.raises(ValueError, match="late_candidates is for the NGnet critics"):
        dataclasses.replace(preset("acrobot", "balance"), deterministic="critic",
                            late_candidates=2)
