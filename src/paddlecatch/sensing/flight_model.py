"""The estimator's flight model: one 1 ms semi-implicit Euler step with quadratic drag,
and its Jacobian.

State ``x = [p_world (3), v_world (3)]`` or, with the drag as a state,
``[p_world, v_world, k_drag]`` with ``k_drag = rho C_d A / (2 m)`` [1/m]. One step
of length ``dt`` [s], the same step as the world's free flight
(:func:`paddlecatch.ball.physics.flight_step`)::

    v' = v + (g - k |v| v) dt,        p' = p + v' dt

Its Jacobian (``tests/test_sensing_filter.py`` checks it against finite differences),
with ``D = d(|v| v)/dv = |v| I + v v^T / |v|``::

    dv'/dv = I - k D dt,   dv'/dk = -|v| v dt,   dp'/dp = I,   dp'/dv = dt dv'/dv,
    dp'/dk = dt dv'/dk,    dk'/dk = 1
"""

from __future__ import annotations

import numpy as np


def flight_step(x: np.ndarray, dt: float, g_world: np.ndarray, k_drag: float) -> np.ndarray:
    """The state ``x`` (6,) or (7,) one step ``dt`` [s] on; ``k_drag`` [1/m] is used when
    ``x`` has no drag entry (with one, the state's own value is)."""
    k = x[6] if len(x) == 7 else k_drag
    v = x[3:6]
    v_new = v + (g_world - k * np.sqrt(v @ v) * v) * dt
    out = x.copy()
    out[0:3] = x[0:3] + v_new * dt
    out[3:6] = v_new
    return out


def flight_jacobian(x: np.ndarray, dt: float, k_drag: float) -> np.ndarray:
    """d flight_step / dx at ``x`` (n, n), n = len(x) (see the module docstring)."""
    n = len(x)
    k = x[6] if n == 7 else k_drag
    v = x[3:6]
    speed = float(np.sqrt(v @ v))
    D = speed * np.eye(3) + (np.outer(v, v) / speed if speed > 0.0 else 0.0)
    dv_dv = np.eye(3) - k * D * dt
    F = np.eye(n)
    F[3:6, 3:6] = dv_dv
    F[0:3, 3:6] = dt * dv_dv
    if n == 7:
        dv_dk = -speed * v * dt
        F[3:6, 6] = dv_dk
        F[0:3, 6] = dt * dv_dk
    return F


def propagate_mean(x: np.ndarray, steps: int, dt: float, g_world: np.ndarray,
                   k_drag: float) -> np.ndarray:
    """``x`` ``steps`` steps on (mean only)."""
    for _ in range(steps):
        x = flight_step(x, dt, g_world, k_drag)
    return x


def propagate(x: np.ndarray, P: np.ndarray, steps: int, dt: float, g_world: np.ndarray,
              k_drag: float, Q_step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mean and covariance ``steps`` steps on: ``P' = F P F^T + Q_step`` per step."""
    for _ in range(steps):
        F = flight_jacobian(x, dt, k_drag)
        x = flight_step(x, dt, g_world, k_drag)
        P = F @ P @ F.T + Q_step
    return x, P


def white_acceleration_noise(n: int, dt: float, q_accel: float, q_drag: float) -> np.ndarray:
    """Process noise of one step: white acceleration of spectral density ``q_accel``
    [m^2/s^3] per axis (the discretised ``[[dt^3/3, dt^2/2], [dt^2/2, dt]] q``), and a
    random walk of the drag state of density ``q_drag`` [1/(m^2 s)] when n = 7."""
    Q = np.zeros((n, n))
    eye = np.eye(3)
    Q[0:3, 0:3] = eye * q_accel * dt**3 / 3.0
    Q[0:3, 3:6] = Q[3:6, 0:3] = eye * q_accel * dt**2 / 2.0
    Q[3:6, 3:6] = eye * q_accel * dt
    if n == 7:
        Q[6, 6] = q_drag * dt
    return Q


__all__ = ["flight_jacobian", "flight_step", "propagate", "propagate_mean",
           "white_acceleration_noise"]
