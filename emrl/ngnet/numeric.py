"""Log-domain helpers and constants shared by the NGnet's E-steps."""

from __future__ import annotations

import math

import numpy as np

LOG_2PI = math.log(2.0 * math.pi)
NEGLIGIBLE = 1e-10  # a responsibility below this leaves a unit's statistics unchanged
REACH = 40.0  # fit_grid leaves out units whose posterior is below e^-40 at every output
EXP_ZERO = -746.0  # exp(x) is 0.0 in double precision for every x <= this
BLOCK_SIZE = 2**18  # fit_grid's E-step goes through its inputs in arrays of about this size


def exp(log_values: np.ndarray) -> np.ndarray:
    """exp of a log-domain array, to the bit (a NaN stays NaN); where it is 0.0 (arguments <=
    EXP_ZERO) it is not computed, since NumPy's exp takes ~5x longer where it underflows."""
    values = np.zeros_like(log_values)
    return np.exp(log_values, out=values, where=~(log_values <= EXP_ZERO))


def logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    """log sum exp over `axis`, kept as a size-1 axis."""
    peak = a.max(axis=axis, keepdims=True)
    peak = np.where(np.isfinite(peak), peak, 0.0)
    return peak + np.log(np.exp(a - peak).sum(axis=axis, keepdims=True))
