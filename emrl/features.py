"""NGnet inputs from observation vectors: scaled, and optionally periodic in the angles."""

from __future__ import annotations

import itertools

import numpy as np


class StateFeatures:
    """Maps states (T, S), angles then velocities, to NGnet inputs (T, dim).

    Each state dimension is divided by its `state_scale`. With `periodic`, each angle q
    becomes (cos q, sin q) / scale instead: states either side of the wrap at +-pi (the
    hanging pendulum) are neighbours, as they are physically, not opposite ends of the box.
    """

    def __init__(self, state_scale, periodic: bool):
        self.scale = np.asarray(state_scale, dtype=float)
        self.angles = self.scale.size // 2
        self.periodic = bool(periodic)
        self.dim = self.scale.size + (self.angles if self.periodic else 0)

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """The inputs of a batch of states."""
        states = np.atleast_2d(states)
        if not self.periodic:
            return states / self.scale
        angles, scale = states[:, :self.angles], self.scale[:self.angles]
        return np.concatenate([np.cos(angles) / scale, np.sin(angles) / scale,
                               states[:, self.angles:] / self.scale[self.angles:]], axis=1)

    def grid(self, points: int) -> np.ndarray:
        """Inputs of `points` states per dimension tiling the box |x_k| <= scale_k, (P^S, dim).

        Periodic angles take `points` values around the whole circle.
        """
        axes = []
        for k, scale in enumerate(self.scale):
            if self.periodic and k < self.angles:
                axes.append(np.linspace(-np.pi, np.pi, points, endpoint=False))
            else:
                axes.append(np.linspace(-scale, scale, points))
        return self(np.array(list(itertools.product(*axes))))
