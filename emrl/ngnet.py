"""Normalized Gaussian network (NGnet) and its on-line EM, eq. (1)-(9) of the paper.

Yoshimoto, Ishii & Sato (2000), Sec. II, after Sato & Ishii (2000). Knows nothing of RL.

Shapes: M units, input x in R^N, output y in R^D, x~ = (x', 1)' in R^K with K = N + 1.

What is stored. The on-line EM keeps, per unit, discounted sums of the sufficient statistics
x~ x~' (whose last row holds x' and 1), y x~' and |y|^2, weighted by the posterior (6), packed
in one array so that the step-wise update (7a) is a few NumPy calls. The parameters depend only
on ratios of these sums, so the normalisation eta(t) of (6) cancels from them; eta(t) of (7b) is
kept for the unit usage <<1>>_i(t), the paper's discounted mean of P_i. The M-step re-solves the
parameters from them each step (8a), (8d), (8e), (9): with N + 1 <= 7 this is as cheap as the
rank-one recursion (8b)-(8c), and it is the same estimator. The solve goes through the
Cholesky factor of the normalised matrix A_i = <<x~ x~'>>_i / <<1>>_i + diag(r_i I, 0), whose
top-left Schur complement is the regularised covariance Sigma_i + r_i I, so that
    x~' A_i^{-1} x~ = 1 + (x - mu_i)' (Sigma_i + r_i I)^{-1} (x - mu_i),
    log|A_i| = log|Sigma_i + r_i I|,
and one factor gives the log-determinants (1b), A_i^{-1} = U_i' U_i (U_i = L_i^{-1}) and W~_i
(8d). The E-step's distances x~' A_i^{-1} x~ of a batch are one matrix product, of the
flattened x~ x~' (the statistics' own first block) with the flattened A_i^{-1}.

The numerical traps of on-line EM and their guards (see the notes):
1. first datum: every unit starts from prior pseudo-counts (`prior_samples`), so eta(t) = 1
   never wipes a unit out and no matrix is ever singular;
2. starved units: each unit forgets in its own time, by lambda(t)^P_i(t) (weight-dependent
   forgetting) instead of lambda(t): a unit that explains nothing neither decays to underflow
   nor is overwritten by far-away samples. While lambda(t) -> 1 this is the paper's estimator
   exactly (the same ratios); with a cap lambda < 1 it forgets per sample it explained;
3. negative variance: sigma_i^2 from (8e) is clamped to `min_variance`;
4. singular inputs: the covariance is regularised by r_i = ridge tr(Sigma_i) / N + ridge_floor;
5. frozen learning rate: lambda(t) is capped by `max_discount` < 1, so learning stays alive.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from emrl import npzfile

FORMAT_VERSION = 1
_KIND = "emrl.NGnet"
_LOG_2PI = math.log(2.0 * math.pi)
_NEGLIGIBLE = 1e-10  # a responsibility below this leaves a unit's statistics unchanged
_REACH = 40.0  # fit_grid leaves out units whose posterior is below e^-40 at every output
_EXP_ZERO = -746.0  # exp(x) is 0.0 in double precision for every x <= this
_BLOCK_SIZE = 2**18  # fit_grid's E-step goes through its inputs in arrays of about this size


@dataclasses.dataclass(frozen=True)
class NGnetConfig:
    """Hyperparameters of an NGnet and its on-line EM; validated on construction.

    Discount schedule [Sato & Ishii 2000, capped here]: lambda(t) = min(max_discount,
    1 - (1 - discount_a) / (discount_a t + discount_b)); eta(t) follows (7b) from eta(0) =
    `initial_eta`. With max_discount < 1, eta(t) tends to 1 - max_discount, never to 0.

    Unit production [criterion of Sato & Ishii 2000, threshold chosen here]: a sample whose
    input is farther than `produce_distance` (Mahalanobis, in each unit's own metric) from
    every unit gets a new unit at x, with covariance diag(init_width^2), output W~ = (0, y),
    variance `init_variance`, and the weight of `prior_samples` samples. Deletion: a unit whose
    usage <<1>>_i(t) (the discounted mean of its posterior, (7a) with f = 1) falls below
    `delete_count` eta(t), i.e. which explained less than `delete_count` samples lately in the
    discount's memory, is removed; 0 disables deletion.
    """

    init_width: float | tuple[float, ...] = 0.3  # std of a new unit, per input dimension
    init_variance: float = 0.1  # sigma^2 of a new unit's output
    prior_samples: float = 1.0  # pseudo-count of a new unit's prior, in samples
    produce_distance: float = 2.0  # Mahalanobis radius beyond which a unit is produced
    delete_count: float = 1e-3  # delete a unit holding fewer effective samples than this
    max_units: int = 200
    initial_eta: float = 1.0  # eta(0) of (7b)
    discount_a: float = 0.999  # a of lambda(t), 0 < a < 1
    discount_b: float = 1.0  # b of lambda(t), > 0
    max_discount: float = 1.0  # cap on lambda(t); < 1 keeps learning alive
    ridge: float = 1e-2  # relative ridge on each covariance, ridge x tr(Sigma_i) / N (trap 4)
    ridge_floor: float = 1e-8  # absolute ridge on each covariance, input units squared
    min_variance: float = 1e-6  # floor of sigma_i^2

    def __post_init__(self):
        widths = np.atleast_1d(np.asarray(self.init_width, dtype=float))
        checks = {
            "init_width": bool(np.all(widths > 0) and np.all(np.isfinite(widths))),
            "init_variance": self.init_variance > 0,
            "prior_samples": self.prior_samples > 0,
            "produce_distance": self.produce_distance > 0,
            "delete_count": self.delete_count >= 0,
            "max_units": isinstance(self.max_units, int) and self.max_units >= 1,
            "initial_eta": 0 < self.initial_eta <= 1,
            "discount_a": 0 < self.discount_a < 1,
            "discount_b": self.discount_b > 0,
            "max_discount": 0 < self.max_discount <= 1,
            "ridge": self.ridge >= 0,
            "ridge_floor": self.ridge_floor > 0,
            "min_variance": self.min_variance > 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"NGnetConfig.{name} is out of range: {getattr(self, name)!r}")

    def to_dict(self) -> dict:
        """The config as plain JSON-able values."""
        values = dataclasses.asdict(self)
        if isinstance(self.init_width, tuple):
            values["init_width"] = list(self.init_width)
        return values

    @classmethod
    def from_dict(cls, values: dict) -> NGnetConfig:
        """Inverse of `to_dict`; unknown keys raise ValueError."""
        unknown = set(values) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown NGnetConfig keys: {', '.join(sorted(unknown))}")
        values = dict(values)
        if isinstance(values.get("init_width"), list):
            values["init_width"] = tuple(values["init_width"])
        return cls(**values)


def _exp(log_values: np.ndarray) -> np.ndarray:
    """exp of a log-domain array, to the bit (a NaN stays NaN); where it is 0.0 (arguments <=
    _EXP_ZERO) it is not computed, since NumPy's exp takes ~5x longer where it underflows."""
    values = np.zeros_like(log_values)
    return np.exp(log_values, out=values, where=~(log_values <= _EXP_ZERO))


def _logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    """log sum exp over `axis`, kept as a size-1 axis."""
    peak = a.max(axis=axis, keepdims=True)
    peak = np.where(np.isfinite(peak), peak, 0.0)
    return peak + np.log(np.exp(a - peak).sum(axis=axis, keepdims=True))


class NGnet:
    """Normalized Gaussian network y(x) = sum_i N_i(x) W~_i x~ (1a) with on-line EM (6)-(9)."""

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
    def precisions_cholesky(self) -> np.ndarray:
        """Lower-triangular U_i with A_i^{-1} = U_i' U_i, (M, K, K); see the module doc."""
        return self._prec_chol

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
        log_norm = -0.5 * ((n + d) * _LOG_2PI + log_det + d * np.log(variance))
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
        log_g += self.input_dim * _LOG_2PI + self._log_det
        log_g *= -0.5
        return log_g

    def _unit_weights(self, xt: np.ndarray) -> np.ndarray:
        """N_i(x) (1c) for a batch x~ (T, K) -> (T, M), normalised in the log domain."""
        return self._normalised(self._log_gaussians(xt))

    @staticmethod
    def _normalised(log_g: np.ndarray) -> np.ndarray:
        """N_i(x) (1c) from log G_i(x) (T, M), which it overwrites."""
        log_g -= log_g.max(axis=1, keepdims=True)
        weights = _exp(log_g)
        weights /= weights.sum(axis=1, keepdims=True)
        return weights

    def _log_output_density(self, y: np.ndarray, unit_outputs: np.ndarray) -> np.ndarray:
        """log Normal(y; W~_i x~, sigma_i^2 I), (T, M)."""
        return (self._log_output_residual(y, unit_outputs)
                - 0.5 * self.output_dim * (_LOG_2PI + np.log(self._variance)))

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
        return log_g - _logsumexp(log_g, axis=1)

    def log_joint(self, x, y) -> np.ndarray:
        """log P(x, y, i | theta) (2) for a batch -> (T, M)."""
        self._require_units()
        x = self._check_x(x)
        y = self._check_y(y, x.shape[0])
        xt = self._augment(x)
        return (self._log_norm - 0.5 * self._mahalanobis(xt) - math.log(self.n_units)
                + self._log_output_residual(y, self._unit_outputs(xt)))

    def posterior(self, x, y) -> np.ndarray:
        """P(i | x, y, theta) (3) for a batch -> (T, M), computed in the log domain."""
        log_joint = self.log_joint(x, y)
        return np.exp(log_joint - _logsumexp(log_joint, axis=1))

    def predict(self, x) -> np.ndarray:
        """Output (1a), y(x) = E[y | x], for a batch (T, N) -> (T, D)."""
        self._require_units()
        xt = self._augment(self._check_x(x))
        # sum_i N_i(x) W~_i, then times x~: (T, D, K) -> (T, D)
        mixed = self._unit_weights(xt) @ self._regressor.reshape(self.n_units, -1)
        return np.einsum("tdk,tk->td", mixed.reshape(xt.shape[0], self.output_dim, self._k), xt)

    expected_output = predict

    def log_conditional(self, x, y) -> np.ndarray:
        """log P(y | x, theta) for a batch -> (T,)."""
        self._require_units()
        x = self._check_x(x)
        y = self._check_y(y, x.shape[0])
        xt = self._augment(x)
        log_g = self._log_gaussians(xt)
        return self._mixture_log_density(log_g - _logsumexp(log_g, axis=1),
                                         self._unit_outputs(xt), y)

    def _mixture_log_density(self, log_weights: np.ndarray, unit_outputs: np.ndarray,
                             y: np.ndarray) -> np.ndarray:
        """log P(y | x) = log sum_i N_i(x) Normal(y; W~_i x~, sigma_i^2 I), (T,), from log N_i
        (T, M) and W~_i x~ (T, M, D)."""
        joint = log_weights + self._log_output_density(y, unit_outputs)
        return _logsumexp(joint, axis=1)[:, 0]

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
        log_weights = log_g - _logsumexp(log_g, axis=1)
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

    def produce(self, x, y) -> int:
        """Production alone: a unit at each sample, in order, still far from every unit (the
        criterion of `partial_fit`); returns how many were added."""
        x = self._check_x(x)
        y = self._check_y(y, x.shape[0])
        if self.n_units == 0:
            self.add_unit(x[0], y[0])
        before = self.n_units
        xts = self._augment(x)
        outer = self._outer(xts)
        self._produce_for(xts, y, outer, self._mahalanobis(xts, outer))
        return self.n_units - before

    # ----------------------------------------------------------------- on-line EM
    def _next_discount(self) -> float:
        """lambda(t) of the next step: the schedule of NGnetConfig, capped."""
        cfg = self.config
        t = self.t + 1
        return min(cfg.max_discount,
                   1.0 - (1.0 - cfg.discount_a) / (cfg.discount_a * t + cfg.discount_b))

    def _features(self, xt: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Packed sufficient statistics (x~ x~', y x~', |y|^2) of a batch x~ (T, K) -> (T, F)."""
        rows = xt.shape[0]
        # (x~', y')' x~' holds x~ x~' above y x~': row-major, it is the packed order.
        outer = (np.concatenate((xt, y), axis=1)[:, :, None] * xt[:, None, :]).reshape(rows, -1)
        return np.concatenate((outer, (y * y).sum(axis=1, keepdims=True)), axis=1)

    def partial_fit(self, x, y, weight=1.0, manage_units: bool = True,
                    batch_size: int = 1) -> NGnet:
        """On-line EM, one step (6)-(9) per sample of `x` (N,) or (T, N), in order.

        `weight` (scalar or (T,), >= 0) multiplies each sample's posterior P_i(t): the actor's
        modified E-step (20b), (22). A zero weight leaves the network unchanged. With
        `manage_units`, units are produced and deleted by the criteria of NGnetConfig.

        `batch_size` > 1 is the mini-batch form: the E-step (3) of `batch_size` consecutive
        samples uses the parameters from before them, and one M-step follows; the discounted
        sums (7a), including each unit's own-time forgetting, are exactly those of the
        sequential steps with those posteriors. 1 is the paper's step-wise algorithm.
        """
        if not (isinstance(batch_size, int) and batch_size >= 1):
            raise ValueError(f"batch_size must be an integer >= 1; got {batch_size!r}")
        x = self._check_x(x)
        y = self._check_y(y, x.shape[0])
        weights = self._check_weights(weight, x.shape[0])
        if self.n_units == 0 and not manage_units:
            raise ValueError("the NGnet has no units yet")
        xts = self._augment(x)
        features = self._features(xts, y)
        if not np.isfinite(features).all():
            raise ValueError("inputs and outputs must be finite (and their squares too)")
        if batch_size == 1:
            for row in range(x.shape[0]):
                if weights[row] != 0.0:
                    self._step(xts[row], y[row], features[row], weights[row], manage_units)
            return self
        used = np.nonzero(weights)[0]
        for start in range(0, used.size, batch_size):
            rows = used[start:start + batch_size]
            self._batch_step(xts[rows], y[rows], features[rows], weights[rows], manage_units)
        return self

    def _step(self, xt: np.ndarray, y: np.ndarray, feature: np.ndarray, weight: float,
              manage_units: bool) -> None:
        """One on-line EM step for one sample x~ (K,), y (D,): few NumPy calls, no loops."""
        cfg = self.config
        if self.n_units == 0:
            self.add_unit(xt[:-1], y)
        outer = feature[:self._k * self._k]  # x~ x~', flattened
        mahalanobis = self._precision @ outer - 1.0
        if (manage_units and self.n_units < cfg.max_units
                and mahalanobis.min() > cfg.produce_distance**2):  # production
            self.add_unit(xt[:-1], y)
            mahalanobis = self._precision @ outer - 1.0
        # E-step (3) with theta(t-1), in the log domain.
        residual = ((y - self._regressor @ xt) ** 2).sum(axis=1)
        log_joint = self._log_norm - 0.5 * (mahalanobis + residual / self._variance)
        posterior = np.exp(log_joint - log_joint.max())
        responsibility = (weight / posterior.sum()) * posterior
        discount = self._next_discount()
        eta = 1.0 / (1.0 + discount / self.eta)  # (7b)
        # (7a) in each unit's own time: forget by lambda^P_i (trap 2), add P_i f. Units
        # with a negligible share are left as they are: for them both terms round to nothing.
        units = np.nonzero(responsibility > _NEGLIGIBLE)[0]
        share = responsibility[units]
        stats = self._stats[units] * np.exp(share * math.log(discount))[:, None]
        self._stats[units] = stats + share[:, None] * feature
        self._usage *= 1.0 - eta  # (7a) with f = 1
        self._usage[units] += eta * share
        self.eta, self.t = eta, self.t + 1
        self._m_step(units)  # (8), (9)
        if manage_units and cfg.delete_count > 0 and self.n_units > 1:  # deletion
            keep = self._usage >= cfg.delete_count * eta
            if not keep.all():
                self.remove_units(keep)

    def _produce_for(self, xts: np.ndarray, ys: np.ndarray, outer: np.ndarray,
                     mahalanobis: np.ndarray) -> bool:
        """Production for a mini-batch, in order: a unit for each sample still far from all.

        `mahalanobis` (B, M) holds the samples' distances to the units (`outer`, their x~ x~'
        flattened); a sample found far from them is checked against the units produced before
        it. True if any was produced.
        """
        cfg = self.config
        far = np.nonzero(mahalanobis.min(axis=1) > cfg.produce_distance**2)[0]
        produced = 0
        for row in far:
            if self.n_units >= cfg.max_units:
                break
            if produced:
                distances = self._precision[-produced:] @ outer[row] - 1.0
                if distances.min() <= cfg.produce_distance**2:
                    continue
            self.add_unit(xts[row, :-1], ys[row])
            produced += 1
        return produced > 0

    def _batch_step(self, xts: np.ndarray, ys: np.ndarray, features: np.ndarray,
                    weights: np.ndarray, manage_units: bool) -> None:
        """B on-line EM steps with one E-step at theta(t-1) and one M-step; see partial_fit."""
        cfg = self.config
        if self.n_units == 0:
            self.add_unit(xts[0, :-1], ys[0])
        outer = features[:, :self._k * self._k]  # x~ x~', flattened
        mahalanobis = self._mahalanobis(xts, outer)
        if manage_units and self._produce_for(xts, ys, outer, mahalanobis):
            mahalanobis = self._mahalanobis(xts, outer)
        # E-step (3) for the whole batch, in the log domain: (B, M), in place.
        log_joint = np.subtract(self._log_norm, np.multiply(mahalanobis, 0.5, out=mahalanobis),
                                out=mahalanobis)
        log_joint += self._log_output_residual(ys, self._unit_outputs(xts))
        log_joint -= log_joint.max(axis=1, keepdims=True)
        posterior = _exp(log_joint)
        responsibility = np.multiply(posterior, (weights / posterior.sum(axis=1))[:, None],
                                     out=posterior)
        responsibility *= responsibility > _NEGLIGIBLE  # the rest set to 0
        # lambda(t) and eta(t) (7b) of the B steps: 1/eta_j = 1 + lambda_j / eta_{j-1}.
        steps = self.t + 1 + np.arange(xts.shape[0])
        discount = np.minimum(cfg.max_discount, 1.0 - (1.0 - cfg.discount_a) / (
            cfg.discount_a * steps + cfg.discount_b))
        product = np.cumprod(discount)
        eta = 1.0 / (product * (1.0 / self.eta + np.cumsum(1.0 / product)))
        # (7a) in each unit's own time: sample j is forgotten by lambda_k^P_ik for k > j;
        # over the units the batch reaches (the others are left as they are).
        units = np.nonzero(responsibility.any(axis=0))[0]
        reached = (responsibility if units.size == responsibility.shape[1]
                   else responsibility[:, units])  # (B, U)
        log_forget = reached * np.log(discount)[:, None]
        later = np.cumsum(log_forget[::-1], axis=0)[::-1] - log_forget  # sum over k > j
        # exp(later) only where a sample reaches a unit: elsewhere its gain is 0 either way.
        gain = np.exp(later, out=np.zeros_like(later), where=reached != 0.0)
        gain *= reached  # (B, U)
        self._stats[units] = (self._stats[units] * np.exp(later[0] + log_forget[0])[:, None]
                              + gain.T @ features)
        log_keep = np.log1p(-eta)  # usage (7a) with f = 1 decays by (1 - eta_k)
        later_keep = np.cumsum(log_keep[::-1])[::-1] - log_keep
        self._usage = (self._usage * math.exp(log_keep.sum())
                       + (eta * np.exp(later_keep)) @ responsibility)
        self.eta, self.t = float(eta[-1]), int(steps[-1])
        self._m_step(units)  # (8), (9)
        if manage_units and cfg.delete_count > 0 and self.n_units > 1:  # deletion
            keep = self._usage >= cfg.delete_count * self.eta
            if not keep.all():
                self.remove_units(keep)

    # ----------------------------------------------------------------- batch EM
    def fit(self, x, y, n_iter: int = 100, tol: float = 1e-8, weight=1.0,
            anchor: float = 0.0, memory: float = 0.0, width_prior: float = 0.0) -> NGnet:
        """Batch EM (3)-(5) from the current units: the reference for the on-line EM.

        The weighted means (5) replace the on-line statistics, so `partial_fit` can go on.
        `weight` (scalar or (T,)) multiplies each sample's posterior, as in the modified
        E-step (20b).
        `anchor` > 0 adds, to every unit's sums, `anchor` pseudo-samples of the parameters it
        had before the fit (its sums rescaled to that count): a unit the data do not reach
        keeps what it was instead of being left without statistics, and every unit is pulled
        toward its old parameters by that many samples.
        `memory` in [0, 1) keeps that fraction of every unit's old sums beside the new data:
        fitted again and again, the units average their data with weights memory^age.
        With neither, a unit whose count from the data is negligible keeps its sums from
        before the fit (it has nothing to be fitted to).
        `width_prior` > 0 adds, to every unit's sums, that many pseudo-samples of a new unit's
        shape at its mean from before the fit (covariance diag(init_width^2), its regressor
        and variance): a conjugate prior on the covariance, so that a unit the data reach
        with a sample or two keeps a width instead of collapsing onto them.
        """
        self._require_units()
        x = self._check_x(x)
        y = self._check_y(y, x.shape[0])
        weights = self._check_weights(weight, x.shape[0])
        features = self._features(self._augment(x), y) * weights[:, None]

        def e_step():
            log_joint = self.log_joint(x, y)  # (3)
            log_norm = _logsumexp(log_joint, axis=1)
            posterior = np.exp(log_joint - log_norm)
            return posterior.T @ features, weights @ posterior, float(weights @ log_norm[:, 0])

        return self._batch_em(e_step, float(weights.sum()), n_iter, tol, anchor, memory,
                              width_prior)

    def fit_grid(self, x, grid, weight, n_iter: int = 100, tol: float = 1e-8,
                 anchor: float = 0.0, memory: float = 0.0) -> NGnet:
        """`fit` on the samples (x_t, y_j) of every input x_t (T, N) and every output y_j of
        `grid` (J, D), sample (t, j) weighted by `weight` (T, J).

        The same EM as `fit` on the T * J samples, computed once per input where they share
        it (the unit weights, outputs and x~ x~' statistics): the actor's quadrature (18).
        """
        self._require_units()
        x = self._check_x(x)
        grid = np.asarray(grid, dtype=float).reshape(-1, self.output_dim)
        rows, points = x.shape[0], grid.shape[0]
        weights = np.asarray(weight, dtype=float)
        if weights.shape != (rows, points):
            raise ValueError(f"weight must have shape ({rows}, {points})")
        weights = self._check_weights(weights.reshape(-1), rows * points).reshape(rows, points)
        xt = self._augment(x)
        outer = self._outer(xt)
        grid_moments = np.stack((np.ones(points), *grid.T, (grid * grid).sum(axis=1)))

        def e_step():
            # log G_i(x) with the output Gaussian's constant: log P(x, y, i) at a zero residual
            log_gate = self._log_norm - 0.5 * self._mahalanobis(xt, outer)  # (T, M)
            outputs = self._unit_outputs(xt)  # (T, M, D)
            reach = self._reach(log_gate, outputs, grid)
            moments = np.empty((rows, grid_moments.shape[0], self.n_units))
            log_norm = np.empty((rows, points))
            block = max(1, _BLOCK_SIZE // (points * reach))  # inputs; any block: same numbers
            for start in range(0, rows, block):
                part = slice(start, start + block)
                moments[part], log_norm[part] = self._grid_posteriors(
                    log_gate[part], outputs[part], grid, weights[part], grid_moments, reach)
            counts = moments[:, 0]
            stats = np.concatenate((counts.T @ outer,
                                    np.einsum("tdm,tk->mdk", moments[:, 1:-1], xt).reshape(
                                        self.n_units, -1),
                                    moments[:, -1].sum(axis=0)[:, None]), axis=1)
            return stats, counts.sum(axis=0), float((weights * log_norm).sum())

        return self._batch_em(e_step, float(weights.sum()), n_iter, tol, anchor, memory)

    def _grid_posteriors(self, log_gate: np.ndarray, outputs: np.ndarray, grid: np.ndarray,
                         weights: np.ndarray, grid_moments: np.ndarray,
                         reach: int) -> tuple[np.ndarray, np.ndarray]:
        """The E-step (3) of `fit_grid` for a block of inputs, over each input's `reach` units
        of largest gate: per input and unit the weighted sums over the grid's outputs y_j of
        r_tji (1, y_j, |y_j|^2), (T, 2 + D, M), and log P(x_t, y_j), (T, J).

        `log_gate` (T, M) and `outputs` (T, M, D) as in `fit_grid`, `weights` (T, J).
        """
        rows, channels = log_gate.shape[0], grid_moments.shape[0]
        units = self._units_in_reach(log_gate, reach)  # (T, U)
        log_gate = np.take_along_axis(log_gate, units, axis=1)
        outputs = np.take_along_axis(outputs, units[:, :, None], axis=1)
        # (3) for (T, J, U), in the log domain, in one array updated in place
        residual = grid[None, :, None, :] - outputs[:, None]  # y_j - W~_i x~
        residual = (residual[..., 0] ** 2 if self.output_dim == 1  # no sum over one output
                    else (residual ** 2).sum(axis=3))
        residual *= 0.5
        residual /= self._variance[units][:, None, :]
        log_joint = np.subtract(log_gate[:, None, :], residual, out=residual)
        peak = log_joint.max(axis=2, keepdims=True)
        log_joint -= peak
        joint = _exp(log_joint)
        total = joint.sum(axis=2, keepdims=True)
        responsibility = np.multiply(joint, weights[:, :, None] / total, out=joint)
        # the sums over j, written at each row's units (flat places channel * M + unit)
        moments = np.zeros((rows, channels * self.n_units))
        places = np.arange(channels)[None, :, None] * self.n_units + units[:, None, :]
        moments[np.arange(rows)[:, None, None], places] = np.einsum(
            "cj,tju->tcu", grid_moments, responsibility)
        log_norm = peak[:, :, 0] + np.log(total[:, :, 0]) - math.log(self.n_units)
        return moments.reshape(rows, channels, self.n_units), log_norm

    def _reach(self, log_gate: np.ndarray, outputs: np.ndarray, grid: np.ndarray) -> int:
        """How many units U of largest `log_gate` (the log joint (2) at a zero residual,
        (T, M)) include, for every input, each unit whose posterior can exceed e^-_REACH at
        some output of `grid`.

        A unit's log joint is at most its log gate; the unit of largest gate has a log joint
        of at least its gate less its largest residual term over the grid: units more than
        _REACH below that bound are left out (their share rounds away beside 1).
        """
        rows = np.arange(log_gate.shape[0])
        best = log_gate.argmax(axis=1)
        worst_residual = ((grid[None, :, :] - outputs[rows, best][:, None, :]) ** 2).sum(
            axis=2).max(axis=1)
        floor = log_gate[rows, best] - 0.5 * worst_residual / self._variance[best]
        return int((log_gate > (floor - _REACH)[:, None]).sum(axis=1).max())

    def _units_in_reach(self, log_gate: np.ndarray, reach: int) -> np.ndarray:
        """For each input, the indices (T, U) of the `reach` units of largest `log_gate`."""
        if reach == self.n_units:
            return np.broadcast_to(np.arange(self.n_units), log_gate.shape)
        return np.argpartition(-log_gate, reach - 1, axis=1)[:, :reach]

    def _batch_em(self, e_step, weight_sum: float, n_iter: int, tol: float,
                  anchor: float, memory: float, width_prior: float = 0.0) -> NGnet:
        """The EM iterations of `fit`: `e_step()` gives the weighted sums (5) of the samples,
        their posteriors' weighted sums and the weighted log likelihood; see `fit` for
        `anchor`, `memory` and `width_prior`."""
        for name, value in (("anchor", anchor), ("width_prior", width_prior)):
            if value < 0:
                raise ValueError(f"{name} must be >= 0; got {value!r}")
        if not 0 <= memory < 1:
            raise ValueError(f"memory must be in [0, 1); got {memory!r}")
        counts = self.counts
        prior = self._stats * (anchor / counts + memory)[:, None]
        if width_prior:
            prior = prior + width_prior * self._shape_stats(
                self._mean, self._regressor, self._init_width, self._variance)
        pseudo = anchor + width_prior  # pseudo-samples a unit, besides the memory's
        prior_usage = pseudo + memory * counts  # the pseudo-samples' posteriors (1 each)
        total = weight_sum + pseudo * self.n_units + memory * counts.sum()
        before = self._stats.copy()
        previous = -np.inf
        for _ in range(n_iter):
            stats, usage, log_likelihood = e_step()  # E-step (3)
            self._stats = stats + prior  # (5), times T: the same ratios
            unreached = self._stats[:, self._k * self._k - 1] < _NEGLIGIBLE  # counts
            self._stats[unreached] = before[unreached]
            self._usage = (usage + prior_usage) / total
            self._m_step()  # M-step
            likelihood = log_likelihood / max(weight_sum, 1e-300)
            if abs(likelihood - previous) <= tol * max(1.0, abs(likelihood)):
                break
            previous = likelihood
        return self

    # ----------------------------------------------------------------- files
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
        net._stats = np.array(state["stats"], dtype=float)
        net._usage = np.array(state["usage"], dtype=float)
        net.t, net.eta = int(state["t"]), float(state["eta"])
        net._init_width = np.array(state["init_width"], dtype=float)
        net._m_step()
        return net

    def save(self, path) -> None:
        """Writes the full state to `.npz` (atomically: temporary file, then rename)."""
        npzfile.save(path, self.state_dict(), _KIND, FORMAT_VERSION)

    @classmethod
    def load(cls, path) -> NGnet:
        """Reads a network written by `save`; a bad file raises ValueError naming it."""
        arrays = npzfile.load(path, _KIND, FORMAT_VERSION, "an NGnet")
        try:
            return cls.from_state_dict(arrays)
        except (KeyError, ValueError, np.linalg.LinAlgError) as error:
            raise ValueError(f"{path}: broken NGnet state ({error})") from None
