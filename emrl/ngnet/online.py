"""The on-line EM (6)-(9) of an NGnet: step-wise, or in mini-batches with the same sums."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from emrl.ngnet import numeric

if TYPE_CHECKING:
    from emrl.ngnet.model import NGnet


class OnlineEM:
    """`NGnet.partial_fit` and its steps: discounted sums (7) in each unit's own time."""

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
        # E-step (3) with theta(t-1): `_e_step` for one sample, written out with scalars'
        # sums (a third of its cost here; the same to rounding, tests/test_ngnet.py).
        residual = ((y - self._regressor @ xt) ** 2).sum(axis=1)
        log_joint = self._log_norm - 0.5 * (mahalanobis + residual / self._variance)
        posterior = np.exp(log_joint - log_joint.max())
        responsibility = (weight / posterior.sum()) * posterior
        discount = self._next_discount()
        eta = 1.0 / (1.0 + discount / self.eta)  # (7b)
        # (7a) in each unit's own time: forget by lambda^P_i (trap 2), add P_i f. Units
        # with a negligible share are left as they are: for them both terms round to nothing.
        units = np.nonzero(responsibility > numeric.NEGLIGIBLE)[0]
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
        responsibility = self._e_step(xts, ys, weights, mahalanobis)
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
