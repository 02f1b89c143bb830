"""Log-domain helpers and constants shared by the NGnet's E-steps."""

from __future__ import annotations

import math

import numpy as np

LOG_2PI = math.log(2.0 * math.pi)
NEGLIGIBLE = 1e-10  # a responsibility below this leaves a unit's statistics unchanged
REACH = 40.0  # fit_grid leaves out units whose posterior is below e^-40 at every output
EXP_ZERO = -746.0  # exp(x) is 0.0 in double precision for every x <= this
FAST_LOW = -700.0  # exp(x) is a normal double, in NumPy's fast loop, for every x >= this
BLOCK_SIZE = 2**18  # fit_grid's E-step goes through its inputs in arrays of about this size


def exp(log_values: np.ndarray) -> np.ndarray:
    """exp of a log-domain array, to the bit (a NaN stays NaN), in NumPy's vectorised loop.

    That loop slows 8-40 times on arguments below about -708 (results that underflow or are
    subnormal), so it runs on the arguments raised to FAST_LOW; the few between EXP_ZERO and
    FAST_LOW are computed again apart, and those at or below EXP_ZERO are 0.0.
    """
    values = np.maximum(log_values, FAST_LOW)
    np.exp(values, out=values)
    low = log_values < FAST_LOW
    values *= ~low
    low &= log_values > EXP_ZERO
    rare = np.flatnonzero(low)
    if rare.size:
        np.put(values, rare, np.exp(np.take(log_values, rare)))
    return values


def logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    """log sum exp over `axis`, kept as a size-1 axis."""
    peak = a.max(axis=axis, keepdims=True)
    peak = np.where(np.isfinite(peak), peak, 0.0)
    return peak + np.log(np.exp(a - peak).sum(axis=axis, keepdims=True))
