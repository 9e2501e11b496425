"""The ball's state."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class BallState(NamedTuple):
    """Ball state in the world frame.

    Attributes:
        p_world: centre position [m], (3,).
        v_world: centre velocity [m/s], (3,).
        w_world: angular velocity [rad/s], (3,).
    """

    p_world: np.ndarray
    v_world: np.ndarray
    w_world: np.ndarray

    @classmethod
    def at(cls, p_world, v_world, w_world=None) -> BallState:
        """A state from array-likes (copied)."""
        w = np.zeros(3) if w_world is None else np.array(w_world, dtype=float)
        return cls(np.array(p_world, dtype=float), np.array(v_world, dtype=float), w)
