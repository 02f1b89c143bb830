"""NGnet and on-line EM, eq. (1)-(9), on their own: recovery, approximation, stability."""

import copy
import dataclasses

import numpy as np
import pytest

from emrl.ngnet import NGnet, NGnetConfig, numeric

# A known stochastic NGnet (2): N = 2, D = 1, three well-separated units.
TRUE_MEANS = np.array([[-2.0, 0.0], [2.0, 1.0], [0.0, -2.5]])
TRUE_STDS = np.array([[0.5, 0.3], [0.4, 0.6], [0.3, 0.3]])
TRUE_REGRESSORS = np.array([[[1.0, -0.5, 0.3]], [[-0.8, 0.2, 1.0]], [[0.4, 1.2, -0.7]]])
TRUE_VARIANCES = np.array([0.01, 0.02, 0.005])


def sample_true_ngnet(rng, size):
    """Complete events (x, y, i) of the stochastic NGnet (2), uniform unit choice."""
    units = rng.integers(0, 3, size)
    x = TRUE_MEANS[units] + TRUE_STDS[units] * rng.standard_normal((size, 2))
    xt = np.concatenate([x, np.ones((size, 1))], axis=1)
    y = np.einsum("tdk,tk->td", TRUE_REGRESSORS[units], xt)
    y += np.sqrt(TRUE_VARIANCES[units])[:, None] * rng.standard_normal((size, 1))
    return x, y


def started_net(config):
    """Three units near (not at) the true ones, predicting zero."""
    net = NGnet(2, 1, config)
    for mean in TRUE_MEANS + 0.3:
        net.add_unit(mean, [0.0], width=0.8, variance=1.0)
    return net


def assert_matches_truth(net, tol_mean, tol_cov, tol_w, tol_var):
    order = [int(np.argmin(np.linalg.norm(net.means - m, axis=1))) for m in TRUE_MEANS]
    assert sorted(order) == [0, 1, 2]
    np.testing.assert_allclose(net.means[order], TRUE_MEANS, atol=tol_mean)
    true_covariances = np.stack([np.diag(s**2) for s in TRUE_STDS])
    np.testing.assert_allclose(net.covariances[order], true_covariances, atol=tol_cov)
    np.testing.assert_allclose(net.regressors[order], TRUE_REGRESSORS, atol=tol_w)
    np.testing.assert_allclose(net.variances[order], TRUE_VARIANCES, rtol=tol_var)


def test_batch_em_recovers_a_known_ngnet():
    x, y = sample_true_ngnet(np.random.default_rng(0), 20_000)
    net = started_net(NGnetConfig(ridge=1e-6)).fit(x, y, n_iter=200)
    assert_matches_truth(net, tol_mean=0.02, tol_cov=0.01, tol_w=0.03, tol_var=0.1)


def test_online_em_converges_to_batch_em_on_the_same_stream():
    """With lambda(t) -> 1 the on-line estimates approach batch EM's as the stream grows."""
    config = NGnetConfig(ridge=1e-6, discount_a=0.9999, discount_b=1.0)
    gaps = []
    for size in (5000, 20_000):
        x, y = sample_true_ngnet(np.random.default_rng(1), size)
        batch = started_net(config).fit(x, y, n_iter=200)
        online = started_net(config).partial_fit(x, y, manage_units=False)
        assert online.n_units == 3
        gaps.append(np.abs(online.variances - batch.variances).max())
    # At 20,000 samples (what remains is the transient of the first posteriors, ~1/T):
    np.testing.assert_allclose(online.means, batch.means, atol=0.002)
    np.testing.assert_allclose(online.covariances, batch.covariances, atol=0.002)
    np.testing.assert_allclose(online.regressors, batch.regressors, atol=0.005)
    np.testing.assert_allclose(online.variances, batch.variances, atol=0.003)
    assert gaps[1] < 0.5 * gaps[0]
    assert_matches_truth(online, tol_mean=0.03, tol_cov=0.015, tol_w=0.05, tol_var=0.4)


def test_sin_from_one_unit_with_production():
    rng = np.random.default_rng(2)
    x = rng.uniform(-np.pi, np.pi, (5000, 1))
    net = NGnet(1, 1, NGnetConfig(init_width=0.3)).partial_fit(x, np.sin(x))
    grid = np.linspace(-np.pi, np.pi, 400)[:, None]
    rmse = np.sqrt(np.mean((net.predict(grid) - np.sin(grid)) ** 2))
    assert rmse < 0.05
    assert 5 <= net.n_units <= 20


def test_smooth_surface_from_one_unit_with_production():
    rng = np.random.default_rng(3)

    def surface(x):
        return (np.sin(x[:, 0]) * np.cos(0.5 * x[:, 1]))[:, None]

    x = rng.uniform(-2.0, 2.0, (20_000, 2))
    net = NGnet(2, 1, NGnetConfig(init_width=0.5)).partial_fit(x, surface(x))
    grid = np.stack(np.meshgrid(np.linspace(-1.9, 1.9, 30), np.linspace(-1.9, 1.9, 30)),
                    axis=-1).reshape(-1, 2)
    rmse = np.sqrt(np.mean((net.predict(grid) - surface(grid)) ** 2))
    assert rmse < 0.06
    assert 8 <= net.n_units <= 60


def test_sampling_matches_conditional_mean_and_mixture_variance():
    x, y = sample_true_ngnet(np.random.default_rng(4), 5000)
    net = started_net(NGnetConfig()).fit(x, y, n_iter=50)
    rng = np.random.default_rng(5)
    for point in ([-1.0, 0.5], [0.9, 0.4], [0.0, -2.0]):   # between units and at one
        xs = np.tile(point, (40_000, 1))
        draws = net.sample(xs, rng)[:, 0]
        weights = np.exp(net.log_unit_weights(xs[:1]))[0]
        unit_means = net.regressors[:, 0, :] @ np.append(point, 1.0)
        mean = weights @ unit_means
        variance = weights @ (net.variances + unit_means**2) - mean**2
        assert net.predict(xs[:1])[0, 0] == pytest.approx(mean)
        assert net.predict(xs[:1])[0, 0] == pytest.approx(mean)
        assert draws.mean() == pytest.approx(mean, abs=4 * np.sqrt(variance / xs.shape[0]))
        assert draws.var() == pytest.approx(variance, rel=0.05)


def test_log_conditional_is_a_density():
    x, y = sample_true_ngnet(np.random.default_rng(6), 3000)
    net = started_net(NGnetConfig()).fit(x, y, n_iter=30)
    ys = np.linspace(-8, 8, 4001)[:, None]
    xs = np.tile([0.5, 0.5], (ys.shape[0], 1))
    density = np.exp(net.log_conditional(xs, ys))
    assert np.sum(density) * (ys[1, 0] - ys[0, 0]) == pytest.approx(1.0, abs=1e-3)
    posterior = net.posterior(x[:10], y[:10])
    np.testing.assert_allclose(posterior.sum(axis=1), 1.0)


def test_sample_with_log_density_is_sample_then_log_conditional_to_the_bit():
    x, y = sample_true_ngnet(np.random.default_rng(6), 3000)
    net = started_net(NGnetConfig()).fit(x, y, n_iter=30)
    xs = np.random.default_rng(7).uniform(-3.0, 3.0, (50, 2))
    drawn, log_density = net.sample_with_log_density(xs, np.random.default_rng(8))
    alone = net.sample(xs, np.random.default_rng(8))
    np.testing.assert_array_equal(drawn, alone)
    np.testing.assert_array_equal(log_density, net.log_conditional(xs, alone))


@pytest.mark.parametrize("outputs", [1, 3])
def test_output_residuals_are_numpys_sum_over_outputs_to_the_bit(outputs):
    """_log_output_residual writes the sum over the outputs out: the same bits as sum(axis)."""
    rng = np.random.default_rng(outputs)
    net = NGnet(2, outputs)
    for mean in rng.standard_normal((7, 2)):
        net.add_unit(mean, rng.standard_normal(outputs), variance=rng.uniform(0.1, 2.0))
    y = rng.standard_normal((300, outputs)) * 10.0
    unit_outputs = rng.standard_normal((300, 7, outputs)) * 10.0
    expected = -0.5 * ((y[:, None, :] - unit_outputs) ** 2).sum(axis=2) / net.variances
    np.testing.assert_array_equal(net._log_output_residual(y, unit_outputs), expected)


def test_log_domain_exp_is_numpys_exp_to_the_bit_in_every_range():
    """numeric.exp, computed apart below FAST_LOW, gives np.exp's bits everywhere: normal,
    subnormal and underflowing results, -inf, NaN, in C- and Fortran-ordered arrays."""
    rng = np.random.default_rng(0)
    values = np.concatenate([rng.uniform(-800.0, -690.0, 3000), rng.uniform(-50.0, 5.0, 3000),
                             [numeric.FAST_LOW, numeric.EXP_ZERO, -745.13, -708.4, -np.inf,
                              np.nan, 0.0, 700.0]])
    rng.shuffle(values)
    with np.errstate(under="ignore"):
        for array in (values, values[:6000].reshape(60, 100), values[:6000].reshape(60, 100).T):
            got = numeric.exp(array)
            np.testing.assert_array_equal(got, np.exp(array))
            assert got.shape == array.shape
            assert not np.signbit(got).any()


def test_parameters_are_always_those_of_the_sums_to_the_bit():
    """add_unit solves only the new unit, the mini-batch step only the units it reached: the
    parameters stay exactly what a solve of every unit from its sums gives."""
    x, y = sample_true_ngnet(np.random.default_rng(9), 600)
    net = NGnet(2, 1, NGnetConfig(init_width=0.3, produce_distance=1.5))
    net.partial_fit(x, y, batch_size=50)
    assert net.n_units > 5  # units were produced along the way
    solved = copy.deepcopy(net)
    solved._m_step()
    for name in NGnet._PARAMETERS:
        np.testing.assert_array_equal(getattr(net, name), getattr(solved, name), name)


def test_weight_two_is_a_doubled_posterior_and_weight_zero_changes_nothing():
    x, y = sample_true_ngnet(np.random.default_rng(7), 500)
    net = started_net(NGnetConfig()).partial_fit(x, y, manage_units=False)
    before = net.state_dict()
    sample_x, sample_y = np.array([-1.8, 0.2]), np.array([0.1])
    net.partial_fit(sample_x, sample_y, weight=0.0)
    for key, value in net.state_dict().items():
        np.testing.assert_array_equal(value, before[key])

    posterior = net.posterior(sample_x, sample_y)[0]
    discount = net._next_discount()
    eta = 1.0 / (1.0 + discount / net.eta)
    xt = np.append(sample_x, 1.0)
    feature = np.concatenate([np.outer(xt, xt).ravel(), np.outer(sample_y, xt).ravel(),
                              [sample_y @ sample_y]])
    doubled = 2.0 * posterior[:, None]
    expected_stats = discount**doubled * before["stats"] + doubled * feature
    expected_usage = (1 - eta) * before["usage"] + eta * doubled[:, 0]
    net.partial_fit(sample_x, sample_y, weight=2.0, manage_units=False)
    np.testing.assert_allclose(net.state_dict()["stats"], expected_stats, rtol=1e-12)
    np.testing.assert_allclose(net.usage, expected_usage, rtol=1e-12)
    assert net.eta == pytest.approx(eta) and net.t == before["t"] + 1


def test_huge_weights_stay_finite():
    x, y = sample_true_ngnet(np.random.default_rng(8), 200)
    net = started_net(NGnetConfig()).partial_fit(x, y, weight=np.full(200, 1e12),
                                                  manage_units=False)
    assert np.all(np.isfinite(net.predict(x)))


def test_stability_soak_moving_regions_starved_units_and_a_line():
    """10^5 updates: regions visited in turn (others starve), then points on a line in 2-D."""
    rng = np.random.default_rng(9)
    config = NGnetConfig(init_width=0.4, max_discount=0.999, min_variance=1e-6, max_units=60)
    net = NGnet(2, 1, config)
    centres = np.array([[-3.0, -3.0], [3.0, 3.0], [-3.0, 3.0], [3.0, -3.0]])
    for block in range(20):
        n = 5000
        if block % 5 == 4:  # near-singular inputs: points on a line
            s = rng.uniform(-4, 4, n)
            x = np.stack([s, 0.5 * s + 1e-9 * rng.standard_normal(n)], axis=1)
        else:
            x = centres[block % 4] + 0.7 * rng.standard_normal((n, 2))
        y = np.sin(x[:, :1]) + 0.1 * x[:, 1:] ** 2
        net.partial_fit(x, y)
        assert np.all(np.isfinite(net.state_dict()["stats"]))
        assert np.all(np.linalg.eigvalsh(net.covariances) > 0)
        assert np.all(net.variances >= config.min_variance)
        assert 1 <= net.n_units <= config.max_units
    assert net.t == 100_000
    assert net.eta >= 1 - config.max_discount - 1e-9
    # What was learned in the first region survives 95,000 updates elsewhere.
    probe = centres[0] + 0.3 * rng.standard_normal((200, 2))
    error = net.predict(probe) - (np.sin(probe[:, :1]) + 0.1 * probe[:, 1:] ** 2)
    assert np.sqrt(np.mean(error**2)) < 0.3


def test_production_respects_max_units_and_deletion_removes_starved_units():
    net = NGnet(1, 1, NGnetConfig(init_width=0.1, max_units=4))
    net.partial_fit(np.linspace(-5, 5, 50)[:, None], np.zeros((50, 1)))
    assert net.n_units == 4
    config = NGnetConfig(init_width=0.3, delete_count=0.01, max_discount=0.99)
    net = NGnet(1, 1, config)
    net.add_unit([0.0], [0.0])
    net.add_unit([3.0], [0.0])  # explains nothing of what follows
    net.partial_fit(np.zeros((500, 1)), np.zeros((500, 1)), manage_units=False)
    assert net.n_units == 2
    net.partial_fit(np.zeros((500, 1)), np.zeros((500, 1)))
    assert net.n_units == 1 and abs(net.means[0, 0]) < 0.1
    disabled = NGnet(1, 1, dataclasses.replace(config, delete_count=0.0))
    disabled.add_unit([0.0], [0.0])
    disabled.add_unit([3.0], [0.0])
    disabled.partial_fit(np.zeros((1000, 1)), np.zeros((1000, 1)))
    assert disabled.n_units == 2
    np.testing.assert_allclose(disabled.means[1], [3.0])  # a starved unit is not overwritten


def test_state_dict_round_trip():
    x, y = sample_true_ngnet(np.random.default_rng(10), 2000)
    net = NGnet(2, 1, NGnetConfig(init_width=(0.5, 0.3))).partial_fit(x, y)
    loaded = NGnet.from_state_dict(net.state_dict())
    np.testing.assert_array_equal(loaded.predict(x), net.predict(x))
    assert loaded.config == net.config and loaded.t == net.t and loaded.eta == net.eta
    net.partial_fit(x[:100], y[:100])
    loaded.partial_fit(x[:100], y[:100])
    np.testing.assert_array_equal(loaded.predict(x), net.predict(x))


def test_set_ridge_solves_every_unit_with_the_new_ridge():
    x, y = sample_true_ngnet(np.random.default_rng(11), 500)
    net = NGnet(2, 1, NGnetConfig(init_width=(0.5, 0.3), ridge=1e-2)).partial_fit(x, y)
    before = net.predict(x)
    net.set_ridge(0.3)
    state = net.state_dict()
    rebuilt = NGnet.from_state_dict(state)  # solves every unit from its statistics
    assert rebuilt.config.ridge == 0.3
    np.testing.assert_array_equal(rebuilt.predict(x), net.predict(x))
    assert np.abs(net.predict(x) - before).max() > 1e-3
    with pytest.raises(ValueError, match="ridge"):
        net.set_ridge(-1.0)


def test_the_ridge_scales_with_the_trace_of_the_covariance():
    rng = np.random.default_rng(12)
    x = rng.normal(size=(400, 2)) * [1.0, 0.01]  # one input spread 100x less than the other
    y = x[:, :1] + x[:, 1:]
    net = NGnet(2, 1, NGnetConfig(ridge=0.1))
    net.add_unit([0.0, 0.0], [0.0])
    net.fit(x, y, n_iter=1)  # one unit: Sigma is the inputs' own covariance
    covariance = x.T @ x / len(x) - np.outer(x.mean(axis=0), x.mean(axis=0))
    ridge = 0.1 * np.trace(covariance) / 2 * np.ones(2)
    expected = covariance + np.diag(ridge + net.config.ridge_floor)
    np.testing.assert_allclose(net.covariances[0], expected, rtol=1e-9)


@pytest.mark.parametrize("field,value", [("init_width", -1.0), ("discount_a", 1.0),
                                         ("max_discount", 0.0), ("max_units", 0),
                                         ("ridge", -1.0), ("initial_eta", 2.0)])
def test_config_rejects_out_of_range_values_by_name(field, value):
    with pytest.raises(ValueError, match=f"NGnetConfig.{field}"):
        dataclasses.replace(NGnetConfig(), **{field: value})


def test_bad_shapes_and_values_raise():
    net = NGnet(2, 1)
    with pytest.raises(ValueError, match="no units"):
        net.predict(np.zeros((1, 2)))
    net.add_unit([0.0, 0.0], [0.0])
    with pytest.raises(ValueError, match="shape"):
        net.predict(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="non-negative"):
        net.partial_fit([0.0, 0.0], [0.0], weight=-1.0)
    with pytest.raises(ValueError, match="finite"):
        net.partial_fit([np.nan, 0.0], [0.0])


def test_mini_batch_of_one_is_the_stepwise_algorithm():
    rng = np.random.default_rng(3)
    x, y = sample_true_ngnet(rng, 400)
    config = NGnetConfig(init_width=0.5, max_discount=0.999, delete_count=0.0)
    stepwise, batched = NGnet(2, 1, config), NGnet(2, 1, config)
    stepwise.partial_fit(x, y)
    xt = batched._augment(x)
    features = batched._features(xt, y)
    for row in range(x.shape[0]):  # the mini-batch code path, one sample at a time
        batched._batch_step(xt[row:row + 1], y[row:row + 1], features[row:row + 1],
                            np.ones(1), True)
    np.testing.assert_allclose(batched.statistics()["xx"], stepwise.statistics()["xx"],
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(batched.usage, stepwise.usage, rtol=1e-9, atol=1e-15)
    assert (batched.t, batched.eta) == (stepwise.t, pytest.approx(stepwise.eta))


def test_mini_batch_recovers_the_true_ngnet_like_the_stepwise_one():
    rng = np.random.default_rng(4)
    x, y = sample_true_ngnet(rng, 6000)
    config = NGnetConfig(produce_distance=1e9, delete_count=0.0, max_discount=0.999)
    errors = {}
    for batch_size in (1, 25):
        net = started_net(config).partial_fit(x, y, batch_size=batch_size)
        test_x, test_y = sample_true_ngnet(np.random.default_rng(5), 2000)
        errors[batch_size] = np.sqrt(np.mean((net.predict(test_x) - test_y) ** 2))
        assert net.t == 6000
    assert errors[25] < 1.2 * errors[1] + 0.02
    zero = started_net(config)
    before = zero.statistics()["xx"].copy()
    zero.partial_fit(x[:50], y[:50], weight=np.zeros(50), batch_size=10)
    np.testing.assert_array_equal(zero.statistics()["xx"], before)
    with pytest.raises(ValueError, match="batch_size"):
        zero.partial_fit(x[:5], y[:5], batch_size=0)


def test_weighted_batch_em_equals_batch_em_on_the_samples_repeated():
    """A weight of 2 in fit is the sample given twice, 0 is the sample left out."""
    x, y = sample_true_ngnet(np.random.default_rng(5), 600)
    weights = np.tile([0.0, 1.0, 2.0], 200)
    repeated = np.repeat(np.arange(600), weights.astype(int))
    weighted = started_net(NGnetConfig()).fit(x, y, n_iter=20, tol=0.0, weight=weights)
    plain = started_net(NGnetConfig()).fit(x[repeated], y[repeated], n_iter=20, tol=0.0)
    np.testing.assert_allclose(weighted.regressors, plain.regressors, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(weighted.variances, plain.variances, rtol=1e-8)
    np.testing.assert_allclose(weighted.means, plain.means, rtol=1e-8, atol=1e-10)


def test_batch_em_on_a_grid_of_outputs_equals_batch_em_on_the_samples():
    """fit_grid is fit on every (x_t, y_j), also where it leaves out units out of reach."""
    rng = np.random.default_rng(7)
    net = NGnet(2, 1, NGnetConfig(min_variance=0.5))
    for centre in rng.uniform(-6, 6, (60, 2)):  # most units far from any one input
        net.add_unit(centre, [rng.normal()], width=0.4, variance=1.0)
    x = rng.uniform(-6, 6, (400, 2))
    grid = np.linspace(-3, 3, 7)
    weights = rng.uniform(0, 1, (400, 7)) * (rng.random((400, 7)) > 0.3)
    reach = net._reach(net._log_norm - 0.5 * net._mahalanobis(net._augment(x)),
                       net._unit_outputs(net._augment(x)), grid[:, None])
    assert reach < net.n_units  # the shortcut is taken
    on_grid = copy.deepcopy(net).fit_grid(x, grid, weights, n_iter=5, tol=0.0, anchor=2.0)
    samples = copy.deepcopy(net).fit(np.repeat(x, 7, axis=0), np.tile(grid, 400)[:, None],
                                     n_iter=5, tol=0.0, weight=weights.reshape(-1), anchor=2.0)
    np.testing.assert_allclose(on_grid.regressors, samples.regressors, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(on_grid.variances, samples.variances, rtol=1e-9)
    np.testing.assert_allclose(on_grid.means, samples.means, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(on_grid.usage, samples.usage, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match="weight"):
        net.fit_grid(x, grid, weights[:, :3])
    with pytest.raises(ValueError, match="weight"):
        net.fit_grid(x, grid, -weights)


def test_batch_em_on_a_grid_gives_the_same_numbers_in_blocks_of_inputs(monkeypatch):
    """fit_grid's E-step goes through the inputs in blocks: to the bit as in one block."""
    rng = np.random.default_rng(8)
    net = NGnet(2, 1, NGnetConfig(min_variance=0.5))
    for centre in rng.uniform(-6, 6, (40, 2)):
        net.add_unit(centre, [rng.normal()], width=0.4, variance=1.0)
    x = rng.uniform(-6, 6, (301, 2))
    grid = np.linspace(-3, 3, 5)
    weights = rng.uniform(0, 1, (301, 5))
    fits = {}
    for size in (numeric.BLOCK_SIZE, 700):  # one block; blocks of a few inputs, the last short
        monkeypatch.setattr(numeric, "BLOCK_SIZE", size)
        fits[size] = [copy.deepcopy(net).fit_grid(x, grid, weights, n_iter=n_iter, tol=tol,
                                                  anchor=2.0).state_dict()
                      for n_iter, tol in ((3, 0.0), (200, 1e-4))]  # the likelihood stops it
    whole, blocks = fits.values()
    for one, other in zip(whole, blocks):
        for key, value in one.items():
            if key != "config":
                assert np.array_equal(value, other[key]), key


def test_anchored_batch_em_keeps_a_unit_no_sample_reaches():
    net = started_net(NGnetConfig())
    net.add_unit([20.0, 20.0], [3.0], width=0.5, variance=0.5)
    before = {"mean": net.means[-1].copy(), "w": net.regressors[-1].copy(),
              "var": net.variances[-1]}
    x, y = sample_true_ngnet(np.random.default_rng(6), 20_000)
    net.fit(x, y, n_iter=30, anchor=1.0)  # one pseudo-sample beside ~6700 per true unit
    np.testing.assert_allclose(net.means[-1], before["mean"], atol=1e-9)
    np.testing.assert_allclose(net.regressors[-1], before["w"], atol=1e-9)
    assert net.variances[-1] == pytest.approx(before["var"])
    alone = started_net(NGnetConfig()).fit(x, y, n_iter=30)  # without the far unit, anchor
    np.testing.assert_allclose(net.regressors[:3], alone.regressors, atol=0.02)
    # the pseudo-sample (old output 0, variance 1) against ~6700 adds up to ~(1 + 3^2) / 6700
    np.testing.assert_allclose(net.variances[:3], alone.variances, atol=0.003)
    with pytest.raises(ValueError, match="anchor"):
        net.fit(x, y, anchor=-1.0)
    with pytest.raises(ValueError, match="weight"):
        net.fit(x, y, weight=-np.ones(20_000))


def test_batch_em_without_anchor_or_memory_leaves_a_unit_no_sample_reaches_as_it_was():
    x, y = sample_true_ngnet(np.random.default_rng(7), 5_000)
    for fit in ("fit", "fit_grid"):
        net = started_net(NGnetConfig())
        net.add_unit([20.0, 20.0], [3.0], width=0.5, variance=0.5)
        before = net.state_dict()
        if fit == "fit":
            net.fit(x, y, n_iter=5)
        else:  # the grid's samples: every input with three outputs, equal weights
            net.fit_grid(x, np.array([-1.0, 0.0, 1.0]), np.full((5_000, 3), 1 / 3), n_iter=5)
        assert net.counts[-1] == pytest.approx(before["stats"][-1, 8])  # (1, 1) of x~ x~'
        np.testing.assert_array_equal(net.state_dict()["stats"][-1], before["stats"][-1])
        assert np.isfinite(net.regressors).all() and np.isfinite(net.variances).all()
        assert not np.allclose(net.state_dict()["stats"][:3], before["stats"][:3])


def test_batch_em_memory_keeps_a_fraction_of_the_last_fit_as_weighted_samples():
    """With one unit (posterior 1), fitting A then B with memory 0.5 is one fit of A and B,
    A weighted 0.5."""
    rng = np.random.default_rng(8)
    a_x, b_x = rng.normal(0, 1, (300, 2)), rng.normal(1, 2, (200, 2))
    a_y, b_y = a_x @ [[1.0], [2.0]] + 0.5, b_x @ [[-1.0], [0.5]]
    one_unit = NGnet(2, 1, NGnetConfig())
    one_unit.add_unit([0.0, 0.0], [0.0], width=1.0, variance=1.0)
    twice = copy.deepcopy(one_unit).fit(a_x, a_y, n_iter=1)
    twice.fit(b_x, b_y, n_iter=1, memory=0.5)
    once = copy.deepcopy(one_unit).fit(
        np.vstack([a_x, b_x]), np.vstack([a_y, b_y]), n_iter=1,
        weight=np.r_[np.full(300, 0.5), np.ones(200)])
    np.testing.assert_allclose(twice.regressors, once.regressors, rtol=1e-10)
    np.testing.assert_allclose(twice.covariances, once.covariances, rtol=1e-10)
    np.testing.assert_allclose(twice.variances, once.variances, rtol=1e-10)
    anchored = copy.deepcopy(twice).fit(b_x, b_y, n_iter=1, anchor=2.0, memory=0.5)
    np.testing.assert_allclose(anchored.usage, [1.0], rtol=1e-12)  # every sample is its own
    with pytest.raises(ValueError, match="memory"):
        twice.fit(b_x, b_y, memory=1.0)


def test_produce_adds_units_only_at_samples_far_from_all_units():
    net = started_net(NGnetConfig(produce_distance=2.0))
    far = np.array([[10.0, 10.0], [10.05, 10.0], [-10.0, 5.0]])
    near = TRUE_MEANS + 0.3
    assert net.produce(near, np.zeros((3, 1))) == 0
    assert net.produce(far, np.ones((3, 1))) == 2  # the second is near the first new unit
    np.testing.assert_allclose(net.means[3:], far[[0, 2]])
    np.testing.assert_allclose(net.predict(far[[0, 2]]), [[1.0], [1.0]], atol=1e-6)


def test_the_step_wise_and_mini_batch_paths_share_one_e_step_to_rounding():
    """One sample through the step-wise path (`_step`, its E-step written out with scalars)
    and through the mini-batch path (`_e_step`): the same posteriors, sums and parameters."""
    x, y = sample_true_ngnet(np.random.default_rng(21), 300)
    base = NGnet(2, 1, NGnetConfig(init_width=(0.5, 0.3))).partial_fit(x[:200], y[:200])
    for row in range(200, 230):
        stepwise = NGnet.from_state_dict(base.state_dict())
        batched = NGnet.from_state_dict(base.state_dict())
        stepwise.partial_fit(x[row], y[row], weight=0.7)
        batched.partial_fit(x[row:row + 1], y[row:row + 1], weight=0.7, batch_size=2)
        assert stepwise.n_units == batched.n_units
        np.testing.assert_allclose(stepwise.statistics()["xx"], batched.statistics()["xx"],
                                   rtol=1e-12, atol=1e-300)
        # rounding is relative to the regressors' scale: an entry near 0 differs relatively
        scale = np.abs(batched.regressors).max()
        np.testing.assert_allclose(stepwise.regressors, batched.regressors, rtol=1e-9,
                                   atol=1e-12 * scale)
        assert stepwise.eta == pytest.approx(batched.eta, rel=1e-12)


def test_load_state_dict_puts_a_state_in_place_and_refuses_other_dimensions():
    x, y = sample_true_ngnet(np.random.default_rng(23), 300)
    net = NGnet(2, 1, NGnetConfig(init_width=(0.5, 0.3), ridge=0.05)).partial_fit(x, y)
    target = NGnet(2, 1)
    target.load_state_dict(net.state_dict())
    assert target.config == net.config and target.t == net.t
    np.testing.assert_array_equal(target.predict(x), net.predict(x))
    with pytest.raises(ValueError, match=r"dimensions \(2, 1\) for an NGnet of \(3, 1\)"):
        NGnet(3, 1).load_state_dict(net.state_dict())
