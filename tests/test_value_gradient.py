"""The value-gradient critic: its least squares, DHP against the Riccati solution, files."""

import dataclasses

import numpy as np
import pytest

from emrl.agent import Agent
from emrl.critics import value_gradient
from emrl.critics.common import NetInputs
from emrl.critics.value_gradient import (AffineModel, LinearField, Line, Quadratic,
                                         ValueGradientCritic)
from emrl.presets import preset, with_overrides

SCALE = np.array([0.3, 0.6, 2.0, 4.0])


def test_a_quadratic_fitted_to_values_is_recovered_and_its_gradient_is_its_derivative():
    rng = np.random.default_rng(0)
    root = rng.normal(size=(4, 4))
    truth = Quadratic(SCALE, rng.normal(), rng.normal(size=4), root + root.T)
    x = rng.uniform(-1, 1, (200, 4)) * SCALE
    fitted = Quadratic.fit_values(x, truth(x), SCALE)
    np.testing.assert_allclose(fitted.hessian, truth.hessian, atol=1e-8)
    np.testing.assert_allclose(fitted.linear, truth.linear, atol=1e-8)
    assert fitted.constant == pytest.approx(truth.constant)
    step = 1e-6 * SCALE[1]
    up, down = x[:3].copy(), x[:3].copy()
    up[:, 1] += step
    down[:, 1] -= step
    np.testing.assert_allclose((truth(up) - truth(down)) / (2 * step),
                               truth.gradient(x[:3])[:, 1], rtol=1e-5)


def test_the_fields_line_integral_is_exact_and_zero_past_a_fall():
    inputs = NetInputs(preset("acrobot", "balance"), 5.0)  # falls at 0.5
    rng = np.random.default_rng(4)
    field = LinearField(inputs, rng.normal(size=(5, 4)))
    x = rng.uniform(-0.8, 0.8, (200, 4)) * SCALE  # none fallen
    np.testing.assert_allclose(LinearField.fit(inputs, x, field(x)).coefficients,
                               field.coefficients, atol=1e-10)
    start = np.array([[0.1, -0.2, 0.5, 1.0], [0.45, 0.0, 0.0, 0.0], [0.6, 0.0, 1.0, 0.0],
                      [0.0, 0.1, 0.0, 0.0]])
    direction = np.array([[0.1, 0.2, -0.3, 0.4], [0.1, 0.0, 1.0, 0.0], [-0.1, 0.0, 0.0, 0.0],
                          [0.0, 0.0, 2.0, 0.0]])
    length = np.array([3.0, 1.5, 4.0, -2.0])  # crosses in, out, into the box; in throughout
    v = np.linspace(0, 1, 200001)[:, None] * length  # (K, N): the trapezoid rule, finely
    points = start + v[..., None] * direction
    slopes = (field(points.reshape(-1, 4)).reshape(points.shape) * direction).sum(axis=2)
    trapezoid = (0.5 * (slopes[1:] + slopes[:-1]) * np.diff(v, axis=0)).sum(axis=0)
    line = Line.of(start, direction, SCALE, inputs.fall_angle)
    np.testing.assert_allclose(field.along(line, length), trapezoid,
                               atol=1e-5)  # the trapezoid's error at the jumps ~ its step
    assert np.all(trapezoid[:3] != 0)


def _linear_system(rng, torque_limit, samples, authority=1.0):
    """Transitions (x, u, R, gamma^k, x') of x' = A x + B u, R = -x'Qx - r u^2 (B scaled by
    `authority`; A is unstable)."""
    dt = 0.1
    a = np.eye(4) + dt * np.array([[0, 0, 1, 0], [0, 0, 0, 1], [2, -1, 0, 0], [-1, 3, 0, 0]])
    b = authority * dt * np.array([0.0, 0.0, -1.0, 2.0])
    q, r = np.diag([4.0, 2.0, 0.2, 0.1]), 0.5
    x = rng.uniform(-1, 1, (samples, 4)) * SCALE * 0.03
    u = rng.uniform(-torque_limit, torque_limit, samples)
    following = x @ a.T + u[:, None] * b
    rewards = -np.einsum("ni,ij,nj->n", x, q, x) - r * u**2
    buffer = np.concatenate([x, u[:, None], rewards[:, None], np.ones((samples, 1)),
                             following], axis=1)
    return buffer, a, b, q, r


def _riccati(a, b, q, r, discount, rounds=2000):
    """P of V(x) = -x'Px for max sum discount^t (-x'Qx - r u^2), x' = Ax + Bu."""
    p = np.zeros_like(q)
    b = b[:, None]
    for _ in range(rounds):
        gain = np.linalg.solve(r + discount * b.T @ p @ b, discount * b.T @ p @ a)
        p = q + r * gain.T @ gain + discount * (a - b @ gain).T @ p @ (a - b @ gain)
    return p


def guards(monkeypatch, growth=True, bound=True, stable=True):
    """The DHP fit's guards as named (the others off), its model from every angle within
    1 rad: the toy system's states reach past the acrobot's 0.25."""
    monkeypatch.setattr(value_gradient, "MODEL_ANGLE", 1.0)
    if not growth:
        monkeypatch.setattr(value_gradient, "GROWTH", np.inf)
    if not bound:
        monkeypatch.setattr(value_gradient, "BOUND", np.inf)
    if not stable:
        monkeypatch.setattr(value_gradient, "closed_loop_radius", lambda *args: 0.0)


def near_config(**changes):
    """The acrobot's emrl preset with DHP states out to a scaled norm of 1."""
    return dataclasses.replace(preset("acrobot", "balance"), value_gradient_near=1.0, **changes)


def test_affine_model_recovers_a_linear_system_and_dhp_its_riccati_value(monkeypatch):
    rng = np.random.default_rng(1)
    config = near_config(quadrature_points=201)
    torque_limit = 5.0
    buffer, a, b, q, r = _linear_system(rng, torque_limit, 400)
    model = AffineModel.fit(buffer, SCALE, torque_limit, angle=1.0)
    x, u = buffer[:5, :4], buffer[:5, 4]
    rewards, following = model.outcome(x, u)
    np.testing.assert_allclose(following, buffer[:5, 7:], atol=1e-10)
    np.testing.assert_allclose(rewards, buffer[:5, 5], atol=1e-10)
    np.testing.assert_allclose(model.state_slope, a.T, atol=1e-10)  # row k: d x' / d x_k
    np.testing.assert_allclose(model.reward_slope(x, u), -2 * x @ q, atol=1e-10)

    guards(monkeypatch)
    monkeypatch.setattr(value_gradient, "DHP_ROUNDS", 300)
    critic = ValueGradientCritic(config, torque_limit)
    critic.buffer.data = buffer
    critic.fit()
    linear = -2 * SCALE[:, None] * _riccati(a, b, q, r, config.gamma ** config.hold)
    # dV/dx = -2Px for V = -x'Px; the greedy u stays within the limits there (|u| <= 2.3),
    # where the soft-max mean of a Q quadratic in u is its maximum: DHP's value iteration
    # is then Riccati's
    size = np.abs(linear).max()
    np.testing.assert_allclose(critic.field.coefficients[1:], linear, atol=1e-4 * size)
    np.testing.assert_allclose(critic.field.coefficients[0], 0.0, atol=1e-4 * size)
    x, u = buffer[:50, :4], np.linspace(-2, 2, 50)
    p = _riccati(a, b, q, r, config.gamma ** config.hold)
    rewards, following = critic.model.outcome(x, u)  # Q = R + gamma^k V(x'), V = -x'Px
    np.testing.assert_allclose(critic.q(x, u), rewards - config.gamma ** config.hold * np.einsum(
        "ni,ij,nj->n", following, p, following), rtol=1e-4)


def _fitted(buffer) -> ValueGradientCritic:
    critic = ValueGradientCritic(near_config(), 5.0)
    critic.buffer.data = buffer
    critic.fit()
    return critic


def test_a_dhp_fit_that_diverges_is_discarded_by_the_growth_guard(monkeypatch):
    rng = np.random.default_rng(5)
    steerable, *_ = _linear_system(rng, 5.0, 400)
    adrift, *_ = _linear_system(rng, 5.0, 400, authority=1e-3)  # the torque cannot hold it
    guards(monkeypatch, growth=False, bound=False, stable=False)
    kept = _fitted(steerable)
    converged = kept.field.coefficients
    kept.buffer.data = adrift
    kept.fit()
    assert np.abs(kept.field.coefficients).max() > 1e3 * np.abs(converged).max()
    monkeypatch.undo()
    guards(monkeypatch, growth=True, bound=False, stable=False)  # the growth guard alone
    strict = _fitted(steerable)
    np.testing.assert_array_equal(strict.field.coefficients, converged)
    converged, model = strict.field.coefficients, strict.model
    strict.buffer.data = adrift
    strict.fit()
    assert strict.field.coefficients is converged and strict.model is model


def test_a_dhp_fit_above_the_bound_is_discarded_and_the_last_one_kept(monkeypatch):
    rng = np.random.default_rng(5)
    steerable, *_ = _linear_system(rng, 5.0, 400)
    other, *_ = _linear_system(rng, 5.0, 400)
    guards(monkeypatch, growth=False, bound=False, stable=False)
    free = _fitted(steerable)
    size = np.abs(free.field.coefficients).max()
    monkeypatch.setattr(value_gradient, "BOUND", 2 * size)  # the bound alone
    bounded = _fitted(steerable)
    np.testing.assert_array_equal(bounded.field.coefficients, free.field.coefficients)
    kept = bounded.field.coefficients
    monkeypatch.setattr(value_gradient, "BOUND", 0.5 * size)
    bounded.buffer.data = other
    bounded.fit()
    assert bounded.field.coefficients is kept  # the new fit was as large: over the bound
    assert not _fitted(steerable).ready  # no fit within the bound yet


def test_a_dhp_fit_whose_policy_leaves_the_models_loop_unstable_is_discarded(monkeypatch):
    config = near_config()
    rng = np.random.default_rng(5)
    steerable, a, b, q, r = _linear_system(rng, 5.0, 400)
    adrift, *_ = _linear_system(rng, 5.0, 400, authority=1e-3)  # the torque cannot hold it
    radius = value_gradient.closed_loop_radius
    guards(monkeypatch, growth=False, bound=False, stable=False)
    free = _fitted(steerable)
    taken = free.field.coefficients
    free.buffer.data = adrift
    free.fit()
    assert free.field.coefficients is not taken  # the unchecked critic takes the new fit
    monkeypatch.setattr(value_gradient, "closed_loop_radius", radius)  # the check alone
    checked = _fitted(steerable)
    np.testing.assert_array_equal(checked.field.coefficients, taken)
    discount = config.gamma ** config.hold
    p = _riccati(a, b, q, r, discount)
    gain = discount * (b @ p @ a) / (r + discount * b @ p @ b)  # u = -gain x holds the loop
    x = steerable[:50, :4]
    assert radius(checked.model, x, -x @ gain) < 1.0 < radius(checked.model, x, x @ gain)
    assert radius(checked.model, x, np.full(50, np.nan)) == np.inf
    kept = checked.field.coefficients
    checked.buffer.data = adrift
    checked.fit()
    assert checked.field.coefficients is kept


def test_the_critic_waits_for_near_states_and_the_actor_with_it(monkeypatch):
    # without the stability check: on 50 states this small the soft-max of T = 0.5 is nearly
    # flat, its policy too weak to hold the unstable toy system, so the check discards the fit
    guards(monkeypatch, stable=False)
    config = preset("acrobot", "balance")
    agent = Agent(config, 5.0)
    assert agent.nets().keys() == {"actor"} and agent.critic_units == 0
    assert not agent.critic.ready
    np.testing.assert_array_equal(agent.critic.q(np.zeros((3, 4)), [0.0, 1.0, 2.0]), 0.0)
    rng = np.random.default_rng(2)
    buffer, *_ = _linear_system(rng, 5.0, value_gradient.MIN_STATES - 1)
    far = buffer.copy()
    far[:, [0, 7]] += 0.2  # away from the upright
    agent.critic.buffer.data = np.concatenate([far, buffer])
    agent.critic.fit()
    assert not agent.critic.ready  # one state short
    agent.critic.buffer.data = np.concatenate([agent.critic.buffer.data, buffer[:1]])
    agent.critic.fit()
    assert agent.critic.ready


def test_a_fitted_critic_saves_and_loads_with_the_agent(monkeypatch):
    guards(monkeypatch)
    config = preset("acrobot", "balance")
    agent = Agent(config, 5.0)
    agent.critic.buffer.data, *_ = _linear_system(np.random.default_rng(3), 5.0, 300)
    agent.critic.fit()
    assert agent.critic.ready
    loaded = Agent.from_state_arrays(agent.state_arrays())
    x = agent.critic.buffer.data[:20, :4]
    u = np.linspace(-5, 5, 20)
    np.testing.assert_array_equal(loaded.critic.q(x, u), agent.critic.q(x, u))
    np.testing.assert_array_equal(loaded.critic.value(x), agent.critic.value(x))
    assert not Agent.from_state_arrays(Agent(config, 5.0).state_arrays()).critic.ready


def test_value_gradient_is_for_the_acrobot_and_learns_between_episodes_only():
    with pytest.raises(ValueError, match="value_gradient is for the acrobot"):
        with_overrides(preset("pendulum", "swingup"), {"critic": "value_gradient"})
    config = preset("acrobot", "balance")
    with pytest.raises(ValueError, match="needs online_critic=false"):
        with_overrides(config, {"online_critic": "true"})
    with pytest.raises(ValueError, match="between episodes only"):
        Agent(config, 5.0).critic.step(np.zeros(4), 0.0, 1.0, 0.99, np.zeros(4), None)
