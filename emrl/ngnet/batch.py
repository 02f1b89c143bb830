"""The batch EM (3)-(5) of an NGnet: `fit` on samples, `fit_grid` on a grid of outputs."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from emrl.ngnet import numeric

if TYPE_CHECKING:
    from emrl.ngnet.model import NGnet


class BatchEM:
    """`NGnet.fit` and `NGnet.fit_grid`: weighted batch EM from the current units."""

    def fit(self, x, y, n_iter: int = 100, tol: float = 1e-8, weight=1.0,
            anchor: float = 0.0, memory: float = 0.0) -> NGnet:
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
        """
        self._require_units()
        x = self._check_x(x)
        y = self._check_y(y, x.shape[0])
        weights = self._check_weights(weight, x.shape[0])
        xt = self._augment(x)
        features = self._features(xt, y) * weights[:, None]
        log_m = math.log(self.n_units)

        def e_step():
            log_joint = self._log_joint(xt, y, self._mahalanobis(xt), offset=log_m)  # (3)
            log_norm = numeric.logsumexp(log_joint, axis=1)
            posterior = np.exp(log_joint - log_norm)
            return posterior.T @ features, weights @ posterior, float(weights @ log_norm[:, 0])

        return self._batch_em(e_step, float(weights.sum()), n_iter, tol, anchor, memory)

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
            log_gate = self._log_gate(self._mahalanobis(xt, outer))  # (T, M)
            outputs = self._unit_outputs(xt)  # (T, M, D)
            reach = self._reach(log_gate, outputs, grid)
            moments = np.empty((rows, grid_moments.shape[0], self.n_units))
            log_norm = np.empty((rows, points))
            block = max(1, numeric.BLOCK_SIZE // (points * reach))  # inputs; any block: same numbers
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
        joint = numeric.exp(log_joint)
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
        (T, M)) include, for every input, each unit whose posterior can exceed e^-numeric.REACH at
        some output of `grid`.

        A unit's log joint is at most its log gate; the unit of largest gate has a log joint
        of at least its gate less its largest residual term over the grid: units more than
        numeric.REACH below that bound are left out (their share rounds away beside 1).
        """
        rows = np.arange(log_gate.shape[0])
        best = log_gate.argmax(axis=1)
        worst_residual = ((grid[None, :, :] - outputs[rows, best][:, None, :]) ** 2).sum(
            axis=2).max(axis=1)
        floor = log_gate[rows, best] - 0.5 * worst_residual / self._variance[best]
        return int((log_gate > (floor - numeric.REACH)[:, None]).sum(axis=1).max())

    def _units_in_reach(self, log_gate: np.ndarray, reach: int) -> np.ndarray:
        """For each input, the indices (T, U) of the `reach` units of largest `log_gate`."""
        if reach == self.n_units:
            return np.broadcast_to(np.arange(self.n_units), log_gate.shape)
        return np.argpartition(-log_gate, reach - 1, axis=1)[:, :reach]

    def _batch_em(self, e_step, weight_sum: float, n_iter: int, tol: float,
                  anchor: float, memory: float) -> NGnet:
        """The EM iterations of `fit`: `e_step()` gives the weighted sums (5) of the samples,
        their posteriors' weighted sums and the weighted log likelihood; see `fit` for
        `anchor` and `memory`."""
        if anchor < 0:
            raise ValueError(f"anchor must be >= 0; got {anchor!r}")
        if not 0 <= memory < 1:
            raise ValueError(f"memory must be in [0, 1); got {memory!r}")
        counts = self.counts
        prior = self._stats * (anchor / counts + memory)[:, None]
        prior_usage = anchor + memory * counts  # the pseudo-samples' posteriors (1 each)
        total = weight_sum + anchor * self.n_units + memory * counts.sum()
        before = self._stats.copy()
        previous = -np.inf
        for _ in range(n_iter):
            stats, usage, log_likelihood = e_step()  # E-step (3)
            self._stats = stats + prior  # (5), times T: the same ratios
            unreached = self._stats[:, self._k * self._k - 1] < numeric.NEGLIGIBLE  # counts
            self._stats[unreached] = before[unreached]
            self._usage = (usage + prior_usage) / total
            self._m_step()  # M-step
            likelihood = log_likelihood / max(weight_sum, 1e-300)
            if abs(likelihood - previous) <= tol * max(1.0, abs(likelihood)):
                break
            previous = likelihood
        return self
