"""What a controller knows about the ball: the one place the ball's state is sensed.

The world holds the true ball; a controller sees it only through a
:class:`BallSensor` made by :func:`make_sensor` - a user's
:class:`~paddlecatch.controller.Controller` run by :func:`paddlecatch.simulate`
and the Gymnasium environment's observation alike. Two modes:

* ``perfect``: the sensor reports the true centre and velocity, at once.
* ``camera``: a simulated camera (:mod:`paddlecatch.sensing.camera`: rate,
  latency, noise, dropped frames) and an extended Kalman filter with the drag
  model (:mod:`paddlecatch.sensing.estimator`) behind the same interface
  (:class:`~paddlecatch.sensing.camera_sensor.CameraSensor`): the estimate,
  predicted across the latency to the tick's time.

(The built-in catcher's episode, :func:`paddlecatch.episode.run_episode`
without a controller, reads the true ball directly with ``perfect`` sensing -
the same thing - and its camera's estimate otherwise, through
:mod:`paddlecatch.sensed_catch`.)
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from paddlecatch.exceptions import ConfigError

SENSING_MODES = ("perfect", "camera")
PLANNED_SENSING_MODES: tuple[str, ...] = ()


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


def make_sensor(mode: str = "perfect", camera=None, estimator=None, physics=None) -> BallSensor:
    """A fresh sensor of ``mode`` for one episode (see the module docstring).

    Args:
        camera, estimator: ``camera``: a :class:`~paddlecatch.sensing.camera.CameraConfig`
            and an :class:`~paddlecatch.sensing.estimator.EstimatorConfig` (defaults if None);
        physics: the ball's :class:`~paddlecatch.ball.params.PhysicsConfig` (its size, mass,
            gravity, step; default if None).

    Raises:
        ConfigError: an unknown or not yet available mode (the message lists the valid ones).
    """
    check_sensing(mode)
    if mode == "camera":
        from paddlecatch.sensing.camera_sensor import CameraSensor

        return CameraSensor(camera, estimator, physics)
    return PerfectSensor()


__all__ = [
    "SENSING_MODES",
    "BallSensor",
    "PerfectSensor",
    "SensedBall",
    "check_sensing",
    "make_sensor",
]
