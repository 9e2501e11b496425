"""Phases of a catch, as recorded in ``episode.npz`` ``phase``."""

from __future__ import annotations

from enum import IntEnum


class Phase(IntEnum):
    """What the arm is doing."""

    WAITING = 0  #: before the motion starts (or no plan: the arm waits)
    INTERCEPT = 1  #: stage 1, following the intercept spline
    DECELERATE = 2  #: stage 2, bringing the ball to rest
    LEVEL_AND_HOLD = 3  #: after the slowdown: level the paddle, stop the arm, hold
    FROZEN = 4  #: the ball left the workspace (or hit the ground): the arm froze
    SETTLE = 5  #: no plan after a bounce: the paddle waits level under the ball until it settles
