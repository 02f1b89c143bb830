"""The NGnet model (1a)-(2), its E-step (3) and M-step (8), (9); see the package's doc."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from emrl.ngnet import numeric
from emrl.ngnet.batch import BatchEM
from emrl.ngnet.config import NGnetConfig
from emrl.ngnet.online import OnlineEM


class NGnet(OnlineEM, BatchEM):
    """Normalized Gaussian network y(x) = sum_i N_i(x) W~_i x~ (1a): parameters, E-step, M-step,
    units and state; its on-line EM (6)-(9) is `OnlineEM`'s, its batch EM (3)-(5) `BatchEM`'s."""

    def __init__(self, input_dim: int, output_dim: int, config: NGnetConfig | None = None):
        """An empty network; units come from `add_unit`, `partial_fit` or `fit`."""
        if input_dim < 1 or output_dim < 1:
            raise ValueError(f"input_dim and output_dim must be >= 1; "
                             f"got {input_dim}, {output_dim}")
        self.config = config or NGnetConfig()
        self.input_dim, self.output_dim = int(input_dim), int(output_dim)
        widths = np.atleast_1d(np.asarray(self.config.init_width, float))
        if widths.size not in (1, self.input_dim):
            raise ValueError(f"NGnetConfig.init_width has {widths.size} values for "
                             f"{self.input_dim} inputs")
        self._init_width = np.broadcast_to(widths, (self.input_dim,)).copy()
        k, d = self.input_dim + 1, self.output_dim
        self._k = k
        # Packed discounted statistics per unit: <<x~ x~'>> (K*K), <<y x~'>> (D*K), <<|y|^2>> (1).
        self._stats = np.zeros((0, k * k + d * k + 1))
        self._usage = np.zeros(0)  # <<1>>_i(t) of (7a), for deletion
        self._mask = np.zeros((k, k))
        self._mask[:-1, :-1] = np.eye(k - 1)  # where the covariance ridge goes in A_i
        self.t = 0  # number of on-line updates so far
        self.eta = self.config.initial_eta  # eta(t) of (7b)
        self._m_step()  # empty parameter arrays

    # ----------------------------------------------------------------- parameters
    @property
    def n_units(self) -> int:
        """Number of units M."""
        return self._stats.shape[0]

    @property
    def means(self) -> np.ndarray:
        """Unit centres mu_i, (M, N) (8a)."""
        return self._mean

    @property
    def covariances(self) -> np.ndarray:
        """Regularised covariances Sigma_i + r_i I, (M, N, N): inverse of (9)'s block."""
        inverse = self._precision.reshape(-1, self._k, self._k)  # A^{-1}
        return np.linalg.inv(inverse[:, :-1, :-1])

    @property
    def regressors(self) -> np.ndarray:
        """Linear regressors W~_i = (W_i, b_i), (M, D, N + 1) (8d)."""
        return self._regressor

    @property
    def variances(self) -> np.ndarray:
        """Output variances sigma_i^2, (M,) (8e)."""
        return self._variance

    @property
    def counts(self) -> np.ndarray:
        """Effective number of samples each unit holds (its discounted sum of P_i), (M,)."""
        return self._stats[:, self._k * self._k - 1]

    @property
    def usage(self) -> np.ndarray:
        """Unit usage <<1>>_i(t), the discounted mean (7a) of the posterior, (M,)."""
        return self._usage

    def statistics(self) -> dict[str, np.ndarray]:
        """Copies of the discounted sums of x~ x~', y x~', |y|^2 per unit."""
        sxx, syx, syy = self._unpack(self._stats)
        return {"xx": sxx.copy(), "yx": syx.copy(), "yy": syy.copy()}

    def _unpack(self, stats: np.ndarray):
        k, d, m = self._k, self.output_dim, stats.shape[0]
        sxx = stats[:, :k * k].reshape(m, k, k)
        syx = stats[:, k * k:k * k + d * k].reshape(m, d, k)
        return sxx, syx, stats[:, -1]

    def _solve(self, stats: np.ndarray) -> tuple[np.ndarray, ...]:
        """M-step for the units of `stats`: (8a), (9) with the ridge, (8d), (8e)."""
        n, d, cfg = self.input_dim, self.output_dim, self.config
        sxx, syx, syy = self._unpack(stats)
        inv_count = 1.0 / sxx[:, -1, -1]
        second = sxx * inv_count[:, None, None]  # [[Sigma + mu mu', mu], [mu', 1]]
        mean = second[:, -1, :-1]  # (8a)
        chol = np.linalg.cholesky(second + self._ridge(second, mean))
        prec_chol = np.linalg.inv(chol)  # U = L^{-1}, A^{-1} = U'U
        log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)  # log|Sigma|
        yx = syx * inv_count[:, None, None]
        precision = prec_chol.transpose(0, 2, 1) @ prec_chol  # A^{-1}
        regressor = yx @ precision  # (8d)
        explained = (regressor * yx).sum(axis=(1, 2))
        variance = np.maximum((syy * inv_count - explained) / d, cfg.min_variance)  # (8e), trap 3
        # log of the normalising constants of (2) without 1/M: G_i and the output Gaussian.
        log_norm = -0.5 * ((n + d) * numeric.LOG_2PI + log_det + d * np.log(variance))
        return (mean.copy(), prec_chol, precision.reshape(-1, self._k * self._k), regressor,
                variance, log_det, log_norm)

    def _ridge(self, second: np.ndarray, mean: np.ndarray) -> np.ndarray:
        """diag(r_i, 0) added to A_i (trap 4), (M, K, K)."""
        cfg = self.config
        trace = np.trace(second, axis1=1, axis2=2) - 1.0 - (mean * mean).sum(axis=1)
        ridge = cfg.ridge * np.maximum(trace, 0.0) / self.input_dim + cfg.ridge_floor
        return ridge[:, None, None] * self._mask

    _PARAMETERS = ("_mean", "_prec_chol", "_precision", "_regressor", "_variance", "_log_det",
                   "_log_norm")

    def _m_step(self, units: np.ndarray | None = None) -> None:
        """Re-solves the parameters of all units, or only of the `units` given (indices)."""
        if units is None:
            for name, value in zip(self._PARAMETERS, self._solve(self._stats)):
                setattr(self, name, value)
        else:
            for name, value in zip(self._PARAMETERS, self._solve(self._stats[units])):
                getattr(self, name)[units] = value

    def set_ridge(self, ridge: float) -> None:
        """The covariance ridge (NGnetConfig.ridge) changed, every unit re-solved (8), (9)."""
        self.config = dataclasses.replace(self.config, ridge=ridge)
        if self.n_units:
            self._m_step()

    # ----------------------------------------------------------------- E-step
    def _augment(self, x: np.ndarray) -> np.ndarray:
        """x~ = (x', 1)' for a batch (T, N) -> (T, K)."""
        xt = np.ones((x.shape[0], self._k))
        xt[:, :-1] = x
        return xt

    def _mahalanobis(self, xt: np.ndarray, outer: np.ndarray | None = None) -> np.ndarray:
        """Squared Mahalanobis distances to each unit, (T, K) -> (T, M): x~' A_i^{-1} x~ - 1.

        `outer` (T, K*K), the flattened x~ x~', if already at hand.
        """
        if outer is None:
            outer = self._outer(xt)
        distances = outer @ self._precision.T
        distances -= 1.0
        return np.maximum(distances, 0.0, out=distances)

    @staticmethod
    def _outer(xt: np.ndarray) -> np.ndarray:
        """The flattened x~ x~' of a batch (T, K) -> (T, K*K)."""
        return (xt[:, :, None] * xt[:, None, :]).reshape(xt.shape[0], -1)

    def _log_gaussians(self, xt: np.ndarray) -> np.ndarray:
        """log G_i(x) (1b) for a batch x~ (T, K) -> (T, M)."""
        log_g = self._mahalanobis(xt)
        log_g += self.input_dim * numeric.LOG_2PI + self._log_det
        log_g *= -0.5
        return log_g

    def _unit_weights(self, xt: np.ndarray) -> np.ndarray:
        """N_i(x) (1c) for a batch x~ (T, K) -> (T, M), normalised in the log domain."""
        return self._normalised(self._log_gaussians(xt))

    @staticmethod
    def _normalised(log_g: np.ndarray) -> np.ndarray:
        """N_i(x) (1c) from log G_i(x) (T, M), which it overwrites."""
        log_g -= log_g.max(axis=1, keepdims=True)
        weights = numeric.exp(log_g)
        weights /= weights.sum(axis=1, keepdims=True)
        return weights

    def _log_gate(self, mahalanobis: np.ndarray) -> np.ndarray:
        """log G_i(x) (1b) with the output Gaussian's constant, from the distances (T, M),
        which it overwrites: log P(x, y, i) (2) at a zero residual, but for 1/M."""
        return np.subtract(self._log_norm, np.multiply(mahalanobis, 0.5, out=mahalanobis),
                           out=mahalanobis)

    def _log_joint(self, xt: np.ndarray, y: np.ndarray, mahalanobis: np.ndarray,
                   offset: float = 0.0) -> np.ndarray:
        """log P(x, y, i) (2) less `offset` (log M gives (2) itself) for a batch, (T, M), from
        the distances `mahalanobis` (T, M), which it overwrites."""
        log_joint = self._log_gate(mahalanobis)
        if offset:
            log_joint -= offset
        log_joint += self._log_output_residual(y, self._unit_outputs(xt))
        return log_joint

    def _e_step(self, xt: np.ndarray, y: np.ndarray, weights: np.ndarray,
                mahalanobis: np.ndarray) -> np.ndarray:
        """E-step (3) of a batch x~ (T, K), y (T, D) at theta(t-1): the posteriors P(i | x, y)
        times each sample's weight (T,), (T, M), those below numeric.NEGLIGIBLE set to 0.

        `mahalanobis` (T, M), the samples' distances to the units, is overwritten.
        """
        log_joint = self._log_joint(xt, y, mahalanobis)
        log_joint -= log_joint.max(axis=1, keepdims=True)
        posterior = numeric.exp(log_joint)
        responsibility = np.multiply(posterior, (weights / posterior.sum(axis=1))[:, None],
                                     out=posterior)
        responsibility *= responsibility > numeric.NEGLIGIBLE
        return responsibility

    def _log_output_density(self, y: np.ndarray, unit_outputs: np.ndarray) -> np.ndarray:
        """log Normal(y; W~_i x~, sigma_i^2 I), (T, M)."""
        return (self._log_output_residual(y, unit_outputs)
                - 0.5 * self.output_dim * (numeric.LOG_2PI + np.log(self._variance)))

    def _unit_outputs(self, xt: np.ndarray) -> np.ndarray:
        """W~_i x~ for a batch (T, K) -> (T, M, D)."""
        outputs = xt @ self._regressor.reshape(-1, self._k).T  # one product: (T, M * D)
        return outputs.reshape(xt.shape[0], self.n_units, self.output_dim)

    def _log_output_residual(self, y: np.ndarray, unit_outputs: np.ndarray) -> np.ndarray:
        """-|y - W~_i x~|^2 / (2 sigma_i^2), (T, M).

        Output by output, the sum over them written out: NumPy's `sum(axis=2)` of the
        squares to the bit, without its slow loops over so short an axis.
        """
        residual = np.subtract(y[:, :1], unit_outputs[..., 0])
        residual *= residual
        for output in range(1, self.output_dim):
            difference = np.subtract(y[:, output:output + 1], unit_outputs[..., output])
            difference *= difference
            residual += difference
        residual *= -0.5
        residual /= self._variance
        return residual

    def _check_x(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != self.input_dim:
            raise ValueError(f"inputs must have shape (T, {self.input_dim}); got {x.shape}")
        return x

    def _check_y(self, y, rows: int) -> np.ndarray:
        y = np.asarray(y, dtype=float).reshape(rows, -1)
        if y.shape[1] != self.output_dim:
            raise ValueError(f"outputs must have {self.output_dim} columns; got {y.shape[1]}")
        return y

    @staticmethod
    def _check_weights(weight, rows: int) -> np.ndarray:
        """Sample weights, a scalar or (T,), finite and >= 0, as a (T,) array."""
        weights = np.asarray(weight, dtype=float)
        if weights.ndim == 0:
            weights = np.full(rows, float(weights))
        if weights.shape != (rows,):
            raise ValueError(f"weight must be a scalar or have shape ({rows},)")
        if not (np.isfinite(weights).all() and (weights >= 0).all()):
            raise ValueError("weights must be finite and non-negative")
        return weights

    def _require_units(self) -> None:
        if self.n_units == 0:
            raise ValueError("the NGnet has no units yet")

    def log_unit_weights(self, x) -> np.ndarray:
        """log N_i(x) = log P(i | x) for a batch (T, N) -> (T, M)."""
        self._require_units()
        log_g = self._log_gaussians(self._augment(self._check_x(x)))
        return log_g - numeric.logsumexp(log_g, axis=1)

    def log_joint(self, x, y) -> np.ndarray:
        """log P(x, y, i | theta) (2) for a batch -> (T, M)."""
        self._require_units()
        x = self._check_x(x)
        y = self._check_y(y, x.shape[0])
        xt = self._augment(x)
        return self._log_joint(xt, y, self._mahalanobis(xt), offset=math.log(self.n_units))

    def posterior(self, x, y) -> np.ndarray:
        """P(i | x, y, theta) (3) for a batch -> (T, M), computed in the log domain."""
        log_joint = self.log_joint(x, y)
        return np.exp(log_joint - numeric.logsumexp(log_joint, axis=1))

    def predict(self, x) -> np.ndarray:
        """Output (1a), y(x) = E[y | x], for a batch (T, N) -> (T, D)."""
        self._require_units()
        xt = self._augment(self._check_x(x))
        # sum_i N_i(x) W~_i, then times x~: (T, D, K) -> (T, D)
        mixed = self._unit_weights(xt) @ self._regressor.reshape(self.n_units, -1)
        return np.einsum("tdk,tk->td", mixed.reshape(xt.shape[0], self.output_dim, self._k), xt)

    def components(self, x) -> tuple[np.ndarray, np.ndarray]:
        """N_i(x) (T, M) and every unit's output W~_i x~ (T, M, D), for a batch (T, N)."""
        self._require_units()
        xt = self._augment(self._check_x(x))
        return self._unit_weights(xt), self._unit_outputs(xt)

    def log_conditional(self, x, y) -> np.ndarray:
        """log P(y | x, theta) for a batch -> (T,)."""
        self._require_units()
        x = self._check_x(x)
        y = self._check_y(y, x.shape[0])
        xt = self._augment(x)
        log_g = self._log_gaussians(xt)
        return self._mixture_log_density(log_g - numeric.logsumexp(log_g, axis=1),
                                         self._unit_outputs(xt), y)

    def _mixture_log_density(self, log_weights: np.ndarray, unit_outputs: np.ndarray,
                             y: np.ndarray) -> np.ndarray:
        """log P(y | x) = log sum_i N_i(x) Normal(y; W~_i x~, sigma_i^2 I), (T,), from log N_i
        (T, M) and W~_i x~ (T, M, D)."""
        joint = log_weights + self._log_output_density(y, unit_outputs)
        return numeric.logsumexp(joint, axis=1)[:, 0]

    def sample(self, x, rng: np.random.Generator) -> np.ndarray:
        """y ~ P(y | x): a unit i ~ N_i(x), then y ~ Normal(W~_i x~, sigma_i^2 I); (T, D)."""
        self._require_units()
        xt = self._augment(self._check_x(x))
        return self._draw(self._unit_weights(xt), self._unit_outputs(xt), rng)

    def sample_with_log_density(self, x, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
        """`sample` and `log_conditional` of the drawn y in one pass: (T, D) and (T,)."""
        self._require_units()
        xt = self._augment(self._check_x(x))
        log_g, outputs = self._log_gaussians(xt), self._unit_outputs(xt)
        log_weights = log_g - numeric.logsumexp(log_g, axis=1)
        y = self._draw(self._normalised(log_g), outputs, rng)
        return y, self._mixture_log_density(log_weights, outputs, y)

    def _draw(self, weights: np.ndarray, outputs: np.ndarray,
              rng: np.random.Generator) -> np.ndarray:
        """A unit i ~ `weights` (T, M), then y ~ Normal(`outputs`_i (T, M, D), sigma_i^2 I)."""
        cumulative = np.cumsum(weights, axis=1)
        draws = rng.random((weights.shape[0], 1)) * cumulative[:, -1:]
        units = np.minimum((cumulative < draws).sum(axis=1), self.n_units - 1)
        means = outputs[np.arange(weights.shape[0]), units]
        noise = rng.standard_normal(means.shape)
        return means + np.sqrt(self._variance[units])[:, None] * noise

    # ----------------------------------------------------------------- units
    def add_unit(self, mean, output, width=None, variance: float | None = None,
                 samples: float | None = None) -> None:
        """Adds a unit at `mean` predicting the constant `output`, as `samples` prior samples."""
        cfg = self.config
        mean = np.asarray(mean, float).reshape(self.input_dim)
        output = np.asarray(output, float).reshape(self.output_dim)
        width = self._init_width if width is None else np.broadcast_to(
            np.asarray(width, float), (self.input_dim,))
        variance = cfg.init_variance if variance is None else float(variance)
        samples = cfg.prior_samples if samples is None else float(samples)
        regressor = np.zeros((self.output_dim, self._k))
        regressor[:, -1] = output
        row = samples * self._shape_stats(mean[None], regressor[None], width,
                                          np.array([variance]))
        self._stats = np.vstack([self._stats, row])
        self._usage = np.append(self._usage, samples * self.eta)  # as many samples in (7a)
        # (8), (9) for the new unit alone: the others' parameters are those of their sums.
        for name, value in zip(self._PARAMETERS, self._solve(row)):
            setattr(self, name, np.concatenate([getattr(self, name), value]))

    def _shape_stats(self, means: np.ndarray, regressors: np.ndarray, width: np.ndarray,
                     variances: np.ndarray) -> np.ndarray:
        """The packed sums of one sample's worth of units at `means` (U, N) with covariance
        diag(width^2), regressors W~ (U, D, K) and output variances (U,): (U, F)."""
        xt = self._augment(means)
        second = xt[:, :, None] * xt[:, None, :]
        second[:, :-1, :-1] += np.diag(width**2)
        yx = regressors @ second
        yy = np.einsum("udk,udk->u", regressors, yx) + self.output_dim * variances
        return np.concatenate([second.reshape(len(xt), -1), yx.reshape(len(xt), -1),
                               yy[:, None]], axis=1)

    def remove_units(self, keep: np.ndarray) -> None:
        """Keeps only the units where the boolean mask `keep` is true."""
        keep = np.asarray(keep, bool)
        self._stats, self._usage = self._stats[keep], self._usage[keep]
        self._m_step()

    # ----------------------------------------------------------------- state
    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed to rebuild the network exactly, as arrays."""
        return {
            "stats": self._stats.copy(),
            "usage": self._usage.copy(),
            "dims": np.array([self.input_dim, self.output_dim]),
            "t": np.array(self.t),
            "eta": np.array(self.eta),
            "init_width": self._init_width.copy(),
            "config": np.array(json.dumps(self.config.to_dict())),
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, np.ndarray]) -> NGnet:
        """Inverse of `state_dict`."""
        config = NGnetConfig.from_dict(json.loads(str(state["config"])))
        input_dim, output_dim = (int(v) for v in state["dims"])
        net = cls(input_dim, output_dim, config)
        net.load_state_dict(state)
        return net

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Puts the state of a `state_dict` of the same dimensions into this network."""
        dims = tuple(int(v) for v in state["dims"])
        if dims != (self.input_dim, self.output_dim):
            raise ValueError(f"a state of dimensions {dims} for an NGnet of "
                             f"{(self.input_dim, self.output_dim)}")
        self.config = NGnetConfig.from_dict(json.loads(str(state["config"])))
        self._stats = np.array(state["stats"], dtype=float)
        self._usage = np.array(state["usage"], dtype=float)
        self.t, self.eta = int(state["t"]), float(state["eta"])
        self._init_width = np.array(state["init_width"], dtype=float)
        self._m_step()


def heaviest(weights: np.ndarray, count: int) -> np.ndarray:
    """The indices (T, count) of each row's `count` largest `weights` (T, M), largest first."""
    count = min(count, weights.shape[1])
    units = np.argpartition(-weights, count - 1, axis=1)[:, :count]
    order = np.argsort(-np.take_along_axis(weights, units, axis=1), axis=1, kind="stable")
    return np.take_along_axis(units, order, axis=1)
