"""The ball's estimator: an extended Kalman filter on position and velocity (and,
optionally, the drag) with the flight model of :mod:`paddlecatch.sensing.flight_model`.

* **Initialisation** from the first ``init_frames`` frames: the weighted least-squares
  fit of ``z_i = p + v tau_i + g (tau_i^2 + tau_i dt) / 2`` (tau_i <= 0 the frame's
  time from the last one: the 1 ms semi-implicit Euler flight exactly; drag
  neglected over those few frames), whose covariance
  ``(sum A_i^T R_i^-1 A_i)^-1`` starts the filter, times ``init_inflation``.
* **Predict** to each frame's instant (1 ms steps, the world's own step), then
  **update** with its position: ``K = P H^T S^-1``, Joseph form.
* **Gating**: a measurement whose squared Mahalanobis distance ``y^T S^-1 y``
  exceeds ``gate_chi2`` (chi-square, 3 degrees of freedom: 16.27 is the 99.9 %
  point) is dropped. ``reset_after`` gated frames in a row mean the ball's motion
  changed (a bounce, a contact): the filter starts again from the frames that
  follow.
* Measurements arrive ``latency`` after their instant: the estimate "now" is the
  filtered state predicted across that latency (:meth:`BallFilter.predict_to`).
* **Contacts the paddle felt** (:meth:`BallFilter.felt`,
  :mod:`paddlecatch.sensing.face_contact`): every prediction across a felt contact
  applies it at its tick - the ball is on the face then, and bounces or sticks as the
  face's restitution says - so the filter continues through a bounce (a new flight)
  instead of gating the frames after it. Frames are always taken in the order of their
  instants, so a frame taken before a contact is filtered before it, and the contact is
  applied again, to the better state, on the next prediction across it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from paddlecatch.exceptions import ConfigError, check_ranges
from paddlecatch.sensing.camera import Measurement
from paddlecatch.sensing.face_contact import FaceContact, apply_contact
from paddlecatch.sensing.flight_model import propagate, white_acceleration_noise

CHI2_3DOF_999 = 16.27  # 99.9 % point of the chi-square distribution with 3 degrees of freedom


@dataclass(frozen=True)
class EstimatorConfig:
    """The filter's assumptions and tuning.

    Attributes:
        drag: the estimator models air drag.
        drag_coefficient: C_d it assumes [-] (0.507 free flight, Cross & Lindsey; see
            facts.md). May differ from the world's.
        estimate_drag: the drag is a state of the filter (starting at the assumed C_d).
        drag_sigma: ``estimate_drag``: initial standard deviation of C_d [-].
        q_accel: white acceleration noise density [m^2/s^3]: what the model misses
            (spin, a drag coefficient off by a few per cent: ~0.1 m/s^2 at 5 m/s).
            0.003: over a 0.3 s flight about 0.03 m/s of velocity wander, so the
            filter keeps averaging the 3 mm frames (0.05 left the estimate 2-4 mm and
            0.03-0.05 m/s off at the intercept, more than the closing window takes).
        q_drag: random walk density of the drag state [1/(m^2 s)].
        init_frames: frames of the least-squares start (>= 2).
        init_inflation: the start's covariance is scaled by this [-].
        gate_chi2: gating threshold on the squared Mahalanobis distance [-].
        reset_after: gated frames in a row after which the filter starts again.
        ready_sigma_v: the estimate is "good enough" to plan on once the standard
            deviation of the velocity along its worst axis is below this [m/s].
        ready_sigma_p: ... and that of the position below this [m].
        contact_sigma_p: a felt contact puts the ball's centre on the face, within this
            standard deviation along its normal [m] (the world's contact leaves it
            exactly there; 0.5 mm for a face whose pose the arm knows to that).
        q_accel_face: the white acceleration noise density of a step that ends on the
            face (a contact felt) [m^2/s^3]: there the ball feels only gravity, the
            air and the face's push, all known (the face is frictionless, as the
            default paddle's), so the filter averages the frames of a ball at rest
            longer: velocity to about 5 mm/s from 3 mm frames (with ``q_accel``'s
            0.003, about 19 mm/s).
        contact_sigma_e: standard deviation of the face's restitution the filter
            assumes [-] (a bounce adds ``(contact_sigma_e * s)^2`` to the variance of
            the velocity along the normal, s the impact speed; balls differ by about
            0.03, see :mod:`paddlecatch.ball.restitution`).
    """

    drag: bool = True
    drag_coefficient: float = 0.507
    estimate_drag: bool = False
    drag_sigma: float = 0.1
    q_accel: float = 0.003
    q_drag: float = 1e-6
    init_frames: int = 3
    init_inflation: float = 2.0
    gate_chi2: float = CHI2_3DOF_999
    reset_after: int = 3
    ready_sigma_v: float = 0.08
    ready_sigma_p: float = 0.005
    contact_sigma_p: float = 0.0005
    q_accel_face: float = 1e-4
    contact_sigma_e: float = 0.03

    def __post_init__(self) -> None:
        checks = {"drag_coefficient": (self.drag_coefficient, 0.0, 2.0),
                  "drag_sigma": (self.drag_sigma, 0.0, 1.0),
                  "q_accel": (self.q_accel, 0.0, 1e4),
                  "q_drag": (self.q_drag, 0.0, 1.0),
                  "init_frames": (self.init_frames, 2, 50),
                  "init_inflation": (self.init_inflation, 1.0, 100.0),
                  "gate_chi2": (self.gate_chi2, 1.0, 1e6),
                  "reset_after": (self.reset_after, 1, 100),
                  "ready_sigma_v": (self.ready_sigma_v, 1e-4, 10.0),
                  "ready_sigma_p": (self.ready_sigma_p, 1e-5, 1.0),
                  "contact_sigma_p": (self.contact_sigma_p, 1e-6, 0.1),
                  "contact_sigma_e": (self.contact_sigma_e, 0.0, 1.0),
                  "q_accel_face": (self.q_accel_face, 0.0, 1e4)}
        check_ranges("estimator", checks)
        for name in ("drag", "estimate_drag"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"estimator.{name}", f"got {getattr(self, name)!r}",
                                  "true or false")


def drag_per_mass(c_d: float, radius: float, mass: float, air_density: float) -> float:
    """k = rho C_d A / (2 m) [1/m] of a ball of ``radius`` [m] and ``mass`` [kg]."""
    return 0.5 * air_density * c_d * math.pi * radius**2 / mass


class BallFilter:
    """The EKF of one episode (stateful).

    Args:
        cfg: the estimator; dt: the model's step [s]; g_world: (3,) gravity [m/s^2];
        k_drag: the assumed drag per mass [1/m] (0 without drag).

    Attributes:
        t: the filtered state's time [s] (None before the start); x: (6,) or (7,)
        the state [m, m/s (, 1/m)]; P: its covariance; gated: frames dropped by
        the gate; resets: restarts after ``reset_after`` gated frames in a row;
        contacts: the felt contacts not yet behind the filtered state (by time).
    """

    def __init__(self, cfg: EstimatorConfig, dt: float, g_world: np.ndarray,
                 k_drag: float) -> None:
        self.cfg = cfg
        self.dt = dt
        self.g_world = np.asarray(g_world, float)
        self.k_drag = k_drag if cfg.drag else 0.0
        self.n = 7 if cfg.estimate_drag and cfg.drag else 6
        self.Q_step = white_acceleration_noise(self.n, dt, cfg.q_accel, cfg.q_drag)
        self.Q_face = white_acceleration_noise(self.n, dt, cfg.q_accel_face, cfg.q_drag)
        self.t: float | None = None
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.gated = 0
        self.resets = 0
        self._in_a_row = 0
        self._first: list[Measurement] = []
        self.contacts: list[FaceContact] = []

    @property
    def started(self) -> bool:
        return self.x is not None

    def _steps(self, t_from: float, t_to: float) -> int:
        return max(0, int(round((t_to - t_from) / self.dt)))

    def _tick(self, t: float) -> int:
        return int(round(t / self.dt))

    def felt(self, contact: FaceContact) -> None:
        """A contact the paddle felt (in the order of their ticks): every prediction
        across its tick applies it (see the module docstring)."""
        self.contacts.append(contact)

    def predict_to(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The state and covariance at ``t`` [s] >= self.t (the filter is unchanged),
        through the felt contacts after self.t and at or before ``t``."""
        x, P, t_from = self.x, self.P, self.t
        k_from, k_to = self._tick(self.t), self._tick(t)
        cfg = self.cfg
        for c in self.contacts:
            k_c = self._tick(c.t)
            if k_from < k_c <= k_to:
                steps = self._steps(t_from, c.t)
                x, P = propagate(x, P, steps - 1, self.dt, self.g_world, self.k_drag,
                                 self.Q_step)
                x, P = propagate(x, P, min(steps, 1), self.dt, self.g_world, self.k_drag,
                                 self.Q_face)  # the step onto the face
                x, P = apply_contact(x, P, c, cfg.contact_sigma_p, cfg.contact_sigma_e)
                t_from = c.t
        return propagate(x, P, self._steps(t_from, t), self.dt, self.g_world, self.k_drag,
                         self.Q_step)

    def contact_between(self, t_from: float, t_to: float) -> bool:
        """Whether a felt contact lies after ``t_from`` and at or before ``t_to`` [s]."""
        k_from, k_to = self._tick(t_from), self._tick(t_to)
        return any(k_from < self._tick(c.t) <= k_to for c in self.contacts)

    def _forget_contacts_before(self, t: float) -> None:
        """Drop the contacts at or before ``t`` [s] (behind the filtered state)."""
        k = self._tick(t)
        if self.contacts and self._tick(self.contacts[0].t) <= k:
            self.contacts = [c for c in self.contacts if self._tick(c.t) > k]

    def _start(self) -> None:
        """The least-squares start from the first frames (see the module docstring)."""
        last = self._first[-1].t_capture
        info, rhs = np.zeros((6, 6)), np.zeros(6)
        for m in self._first:
            tau = m.t_capture - last
            A = np.hstack([np.eye(3), tau * np.eye(3)])
            W = np.linalg.inv(m.R + 1e-12 * np.eye(3))
            info += A.T @ W @ A
            # the world's semi-implicit Euler: p(tau) = p + v tau + g (tau^2 + tau dt) / 2
            rhs += A.T @ W @ (m.p_world - 0.5 * self.g_world * (tau**2 + tau * self.dt))
        cov = np.linalg.inv(info)
        x = cov @ rhs
        P = cov * self.cfg.init_inflation
        if self.n == 7:
            x = np.append(x, self.k_drag)
            P = np.pad(P, ((0, 1), (0, 1)))
            P[6, 6] = (self.k_drag / max(self.cfg.drag_coefficient, 1e-9)
                       * self.cfg.drag_sigma) ** 2
        self.t, self.x, self.P = last, x, P
        self._first = []

    def restart(self) -> None:
        """Forget the state: start again from the next frames (the ball's motion changed)."""
        self.x = self.P = self.t = None
        self._first = []
        self._in_a_row = 0

    def update(self, m: Measurement) -> bool:
        """Take measurement ``m`` (frames in the order of their instants); False when
        the gate dropped it."""
        if not self.started:
            # the start fits one free flight: the frames before a contact are of another
            self._first = [f for f in self._first if not self.contact_between(f.t_capture,
                                                                              m.t_capture)]
            self._forget_contacts_before(m.t_capture)
            self._first.append(m)
            if len(self._first) >= self.cfg.init_frames:
                self._start()
            return True
        x, P = self.predict_to(m.t_capture)
        y = m.p_world - x[0:3]
        S = P[0:3, 0:3] + m.R
        S_inv = np.linalg.inv(S)
        if float(y @ S_inv @ y) > self.cfg.gate_chi2:
            self.gated += 1
            self._in_a_row += 1
            self.t, self.x, self.P = m.t_capture, x, P  # predicted: keep the time moving
            self._forget_contacts_before(m.t_capture)
            if self._in_a_row >= self.cfg.reset_after:
                self.resets += 1
                self._in_a_row = 0
                self.x = self.P = self.t = None
                self._first = [m]
            return False
        self._in_a_row = 0
        K = P[:, 0:3] @ S_inv
        x = x + K @ y
        IKH = np.eye(self.n)
        IKH[:, 0:3] -= K
        P = IKH @ P @ IKH.T + K @ m.R @ K.T
        self.t, self.x, self.P = m.t_capture, x, 0.5 * (P + P.T)
        self._forget_contacts_before(m.t_capture)
        return True

    def ready(self, sigma_p: float | None = None, sigma_v: float | None = None) -> bool:
        """Whether the estimate is good enough to plan on: the largest standard deviation
        of the position under ``sigma_p`` [m] and of the velocity under ``sigma_v``
        [m/s] (None: ``ready_sigma_p``, ``ready_sigma_v``; the largest eigenvalue of
        each block)."""
        if not self.started:
            return False
        sigma_p = self.cfg.ready_sigma_p if sigma_p is None else sigma_p
        sigma_v = self.cfg.ready_sigma_v if sigma_v is None else sigma_v
        sig_p = math.sqrt(float(np.linalg.eigvalsh(self.P[0:3, 0:3])[-1]))
        sig_v = math.sqrt(float(np.linalg.eigvalsh(self.P[3:6, 3:6])[-1]))
        return sig_p <= sigma_p and sig_v <= sigma_v


__all__ = ["CHI2_3DOF_999", "BallFilter", "EstimatorConfig", "drag_per_mass"]
