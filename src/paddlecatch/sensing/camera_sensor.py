"""``camera`` sensing: the simulated camera and the filter behind the sensor interface.

Every 1 ms tick :meth:`CameraSensor.observe` is given the true ball (which it
shows only to the camera), takes the frame that falls in the tick, hands the
filter every measurement that has arrived by then (its latency elapsed) and
returns the estimate predicted to "now" - the tick's time. Before the filter has
started (the first frames), the sensed ball is NaN. A contact the paddle felt
(:meth:`CameraSensor.felt`, before the tick's :meth:`CameraSensor.observe`) goes to
the filter, which applies it to every prediction across its tick
(:mod:`paddlecatch.sensing.face_contact`).
"""

from __future__ import annotations

from collections import deque
from typing import NamedTuple

import numpy as np

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.sensing.camera import Camera, CameraConfig, Measurement
from paddlecatch.sensing.estimator import BallFilter, EstimatorConfig, drag_per_mass
from paddlecatch.sensing.face_contact import FaceContact
from paddlecatch.sensing.flight_model import flight_step

_UNSEEN = np.full(3, np.nan)
_UNSEEN.setflags(write=False)


class FrameRecord(NamedTuple):
    """One measurement as the estimator took it.

    Attributes:
        t: when it arrived [s]; measurement: the frame; accepted: passed the gate;
        x_now: (n,) the estimate at t (NaN before the filter started);
        P_now: (n, n) its covariance.
    """

    t: float
    measurement: Measurement
    accepted: bool
    x_now: np.ndarray
    P_now: np.ndarray


class CameraSensor:
    """A camera and its estimator for one episode (stateful).

    Args:
        camera: the camera's configuration; estimator: the filter's;
        physics: the ball's size and mass, gravity and the step (the drag the
            estimator assumes comes from ``estimator``, not from the world's).

    Attributes:
        frames: :class:`FrameRecord` of every measurement that arrived.
    """

    mode = "camera"

    def __init__(self, camera: CameraConfig | None = None,
                 estimator: EstimatorConfig | None = None,
                 physics: PhysicsConfig | None = None) -> None:
        self.camera_cfg = camera or CameraConfig()
        self.estimator_cfg = estimator or EstimatorConfig()
        physics = physics or PhysicsConfig()
        self.dt = physics.dt
        self.k_drag = drag_per_mass(self.estimator_cfg.drag_coefficient, physics.ball_radius,
                                    physics.ball_mass, physics.air_density)
        self.camera = Camera(self.camera_cfg, physics.dt)
        self.filter = BallFilter(self.estimator_cfg, physics.dt, physics.g_world, self.k_drag)
        self._g = physics.g_world
        self._pending: deque[Measurement] = deque()
        self.frames: list[FrameRecord] = []
        self._x_now: np.ndarray | None = None
        self._t_now: float | None = None
        self._felt_t: float | None = None

    @property
    def k_drag_assumed(self) -> float:
        """The drag per mass the estimator (and so the planner) assumes [1/m]."""
        return self.k_drag if self.estimator_cfg.drag else 0.0

    def felt(self, contact: FaceContact) -> None:
        """The paddle felt the ball in the tick ending at ``contact.t`` [s]: the estimate
        from that tick on goes through the contact (:meth:`BallFilter.felt`)."""
        self.filter.felt(contact)
        self._felt_t = contact.t

    def observe(self, t: float, p_world: np.ndarray, v_world: np.ndarray):
        """The estimated ball at ``t`` [s] (the true ``v_world`` is not used)."""
        from paddlecatch.sensing import SensedBall

        frame = self.camera.capture(t, p_world)
        if frame is not None:
            self._pending.append(frame)
        arrived = False
        while self._pending and self._pending[0].t_arrival <= t + 0.5 * self.dt:
            m = self._pending.popleft()
            accepted = self.filter.update(m)
            arrived = True
            if self.filter.started:
                x, P = self.filter.predict_to(t)
            else:
                x, P = np.full(self.filter.n, np.nan), np.full((self.filter.n,) * 2, np.nan)
            self.frames.append(FrameRecord(t, m, accepted, x, P))
        if not self.filter.started:  # (the filter starts again only on a frame's arrival)
            return SensedBall(_UNSEEN, _UNSEEN)
        felt = (self._felt_t is not None and self._t_now is not None
                and self._t_now < self._felt_t <= t + 0.5 * self.dt)
        if arrived or self._x_now is None or felt:
            self._x_now = self.frames[-1].x_now if arrived else self.filter.predict_to(t)[0]
        else:
            steps = int(round((t - self._t_now) / self.dt))
            for _ in range(steps):
                self._x_now = flight_step(self._x_now, self.dt, self._g, self.k_drag_assumed)
        self._t_now = t
        return SensedBall(self._x_now[0:3].copy(), self._x_now[3:6].copy())

    def last_estimate(self) -> tuple[float, np.ndarray] | None:
        """The time [s] and a copy of the last estimate returned (None before the first)."""
        return None if self._x_now is None else (self._t_now, self._x_now.copy())

    def covariance_now(self, t: float) -> np.ndarray:
        """The estimate's covariance at ``t`` [s] (NaN before the filter started)."""
        if not self.filter.started:
            return np.full((self.filter.n,) * 2, np.nan)
        return self.filter.predict_to(t)[1]

    def ready(self, sigma_p: float | None = None, sigma_v: float | None = None) -> bool:
        """The estimate is good enough to plan on (:meth:`BallFilter.ready`)."""
        return self.filter.ready(sigma_p, sigma_v)


__all__ = ["CameraSensor", "FrameRecord"]
