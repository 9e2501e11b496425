"""What a controller knows about the ball: the one place the ball's state is sensed.

The world holds the true ball; a controller sees it only through a
:class:`BallSensor` made by :func:`make_sensor` - a user's
:class:`~paddlecatch.controller.Controller` run by :func:`paddlecatch.simulate`
and the Gymnasium environment's observation alike. Today there is one mode:

* ``perfect``: the sensor reports the true centre and velocity, at once.

A camera model (latency, noise, a filter) is planned; it will be another mode
behind this interface, and every caller of :func:`make_sensor` gets it.
(The built-in catcher's episode, :func:`paddlecatch.episode.run_episode`
without a controller, reads the true ball directly: with perfect sensing that
is the same thing.)
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from paddlecatch.exceptions import ConfigError

SENSING_MODES = ("perfect",)
PLANNED_SENSING_MODES = ("camera",)


class SensedBall(NamedTuple):
    """The ball as a controller sees it.

    Attributes:
        p_world: (3,) centre [m], world (robot base) frame.
        v_world: (3,) velocity [m/s], world frame.
    """

    p_world: np.ndarray
    v_world: np.ndarray


@runtime_checkable
class BallSensor(Protocol):
    """Turns the true ball at time ``t`` [s] into what a controller sees."""

    def observe(self, t: float, p_world: np.ndarray, v_world: np.ndarray) -> SensedBall:
        """The sensed ball at ``t`` [s] given the true centre [m] and velocity [m/s]."""
        ...


class PerfectSensor:
    """``perfect`` sensing: the true state, without delay (the arrays as given, never
    changed by the sensor)."""

    mode = "perfect"

    def observe(self, t: float, p_world: np.ndarray, v_world: np.ndarray) -> SensedBall:
        return SensedBall(p_world, v_world)


def check_sensing(mode: str) -> str:
    """``mode`` if it is a sensing mode, else :class:`ConfigError` listing the valid ones."""
    if mode in SENSING_MODES:
        return mode
    if mode in PLANNED_SENSING_MODES:
        raise ConfigError("sensing", f"{mode!r} sensing is not available yet",
                          ", ".join(SENSING_MODES))
    raise ConfigError("sensing", f"unknown sensing mode {mode!r}", ", ".join(SENSING_MODES))


def make_sensor(mode: str = "perfect") -> BallSensor:
    """A fresh sensor of ``mode`` for one episode (see the module docstring).

    Raises:
        ConfigError: an unknown or not yet available mode (the message lists the valid ones).
    """
    check_sensing(mode)
    return PerfectSensor()


__all__ = [
    "SENSING_MODES",
    "BallSensor",
    "PerfectSensor",
    "SensedBall",
    "check_sensing",
    "make_sensor",
]
