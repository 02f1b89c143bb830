"""The hyperparameters of an NGnet and its on-line EM."""

from __future__ import annotations

import dataclasses

import numpy as np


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
