"""Time profiles used by the references: quintic boundary splines and smooth steps.

All functions are vectorised: a leading batch axis B broadcasts through.
"""

from __future__ import annotations

import numpy as np


def quintic_coefficients(
    p0: np.ndarray, v0: np.ndarray, a0: np.ndarray,
    p1: np.ndarray, v1: np.ndarray, a1: np.ndarray, duration: np.ndarray,
) -> np.ndarray:
    """Coefficients of the quintic with given position, velocity and acceleration
    at both ends, in the normalised time s = t / T in [0, 1].

    Args:
        p0, v0, a0, p1, v1, a1: (B, 3) boundary states [m, m/s, m/s^2].
        duration: (B,) T [s].

    Returns:
        (B, 6, 3) coefficients c such that p(s) = sum_k c_k s^k, with
        velocities and accelerations scaled to s (v T, a T^2).
    """
    T = np.asarray(duration, dtype=float)[:, None]
    V0, A0, V1, A1 = v0 * T, a0 * T**2, v1 * T, a1 * T**2
    d = p1 - p0 - V0 - 0.5 * A0
    dv = V1 - V0 - A0
    da = A1 - A0
    c3 = 10 * d - 4 * dv + 0.5 * da
    c4 = -15 * d + 7 * dv - da
    c5 = 6 * d - 3 * dv + 0.5 * da
    return np.stack([p0, V0, 0.5 * A0, c3, c4, c5], axis=1)


# Derivatives 0..3 of s^4..s^7 at s = 1 (rows), inverted once.
SEPTIC_END = np.array([
    [1.0, 1.0, 1.0, 1.0],
    [4.0, 5.0, 6.0, 7.0],
    [12.0, 20.0, 30.0, 42.0],
    [24.0, 60.0, 120.0, 210.0],
])
SEPTIC_END_INVERSE = np.linalg.inv(SEPTIC_END)


def septic_coefficients(
    p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, j0: np.ndarray,
    p1: np.ndarray, v1: np.ndarray, a1: np.ndarray, j1: np.ndarray, duration: np.ndarray,
) -> np.ndarray:
    """Coefficients (B, 8, 3) of the degree-7 polynomial with given position,
    velocity, acceleration and jerk at both ends, in s = t / T (derivatives
    scaled by powers of T, as in :func:`quintic_coefficients`)."""
    T = np.asarray(duration, dtype=float)[:, None]
    c0, c1, c2, c3 = p0, v0 * T, 0.5 * a0 * T**2, j0 * T**3 / 6.0
    residual = np.stack([
        p1 - (c0 + c1 + c2 + c3),
        v1 * T - (c1 + 2 * c2 + 3 * c3),
        a1 * T**2 - (2 * c2 + 6 * c3),
        j1 * T**3 - 6 * c3,
    ], axis=1)
    high = SEPTIC_END_INVERSE @ residual
    return np.concatenate([np.stack([c0, c1, c2, c3], axis=1), high], axis=1)


def polynomial_eval(
    coeffs: np.ndarray, s: np.ndarray, duration: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration of polynomials (B, K, 3) in s, at s in [0, 1].

    Returns p (B, 3) [m], v (B, 3) [m/s], a (B, 3) [m/s^2].
    """
    s = np.clip(s, 0.0, 1.0)[:, None]
    T = np.asarray(duration, dtype=float)[:, None]
    K = coeffs.shape[1]
    p = coeffs[:, K - 1]
    dp = (K - 1) * coeffs[:, K - 1]
    ddp = (K - 1) * (K - 2) * coeffs[:, K - 1]
    for k in range(K - 2, -1, -1):
        p = p * s + coeffs[:, k]
        if k >= 1:
            dp = dp * s + k * coeffs[:, k]
        if k >= 2:
            ddp = ddp * s + k * (k - 1) * coeffs[:, k]
    return p, dp / T, ddp / T**2


def quintic_eval(
    coeffs: np.ndarray, s: np.ndarray, duration: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration of quintics at s in [0, 1].

    Args:
        coeffs: (B, 6, 3) from :func:`quintic_coefficients`.
        s: (B,) normalised time (clipped to [0, 1]).
        duration: (B,) T [s].

    Returns:
        p (B, 3) [m], v (B, 3) [m/s], a (B, 3) [m/s^2].
    """
    s = np.clip(s, 0.0, 1.0)[:, None]
    T = np.asarray(duration, dtype=float)[:, None]
    c = coeffs
    p = c[:, 0] + s * (c[:, 1] + s * (c[:, 2] + s * (c[:, 3] + s * (c[:, 4] + s * c[:, 5]))))
    dp = c[:, 1] + s * (2 * c[:, 2] + s * (3 * c[:, 3] + s * (4 * c[:, 4] + s * 5 * c[:, 5])))
    ddp = 2 * c[:, 2] + s * (6 * c[:, 3] + s * (12 * c[:, 4] + s * 20 * c[:, 5]))
    return p, dp / T, ddp / T**2


def smoothstep7(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Degree-7 smooth step 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7 and its derivative
    140 s^3 (1 - s)^3, s clipped to [0, 1]: velocity, acceleration and jerk are
    zero at both ends, so a motion that starts or ends with it has no jerk jump
    (Franka checks jerk)."""
    s = np.clip(s, 0.0, 1.0)
    return s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3), 140 * s**3 * (1 - s) ** 3


def smoothstep5(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk step 10 s^3 - 15 s^4 + 6 s^5 and its derivative d/ds, s clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2), 30 * s**2 * (1 - s) ** 2


def stop_profile(
    v0: np.ndarray, a0: np.ndarray, tau: np.ndarray, duration: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A velocity profile that brings (v0, a0) to rest over ``duration``.

    v(s) = (1 - s)^3 (v0 + b s), b = 3 v0 + T a0, s = tau / T: velocity and
    acceleration match (v0, a0) at the start; velocity, acceleration and jerk
    are zero at the end, so the paddle's motion stays smooth into the hold.

    Args:
        v0, a0: (B, 3) initial velocity [m/s] and acceleration [m/s^2].
        tau: (B,) time since the start [s].
        duration: (B,) T [s].

    Returns:
        displacement (B, 3) [m], velocity (B, 3) [m/s], acceleration (B, 3)
        [m/s^2] at ``tau``; after T the displacement stays at
        :func:`stop_distance`.
    """
    T = np.asarray(duration, dtype=float)[:, None]
    s = np.clip(np.asarray(tau, dtype=float)[:, None] / T, 0.0, 1.0)
    b = 3.0 * v0 + T * a0
    w = 1.0 - s
    w3, w4 = w**3, w**4
    disp = T * (v0 * (1.0 - w4) / 4.0 + b * (1.0 / 20.0 - w4 / 4.0 + w4 * w / 5.0))
    vel = w3 * (v0 + b * s)
    acc = w**2 * (b - 3.0 * v0 - 4.0 * b * s) / T
    return disp, vel, acc


def stop_initial_jerk(v0: np.ndarray, a0: np.ndarray, duration: np.ndarray) -> np.ndarray:
    """Jerk (B, 3) of :func:`stop_profile` at its start [m/s^3]: -(12 v0 + 6 T a0) / T^2."""
    T = np.asarray(duration, dtype=float)[:, None]
    return -(12.0 * v0 + 6.0 * T * a0) / T**2


def stop_distance(v0: np.ndarray, a0: np.ndarray, duration: np.ndarray) -> np.ndarray:
    """Final displacement (B, 3) of :func:`stop_profile` [m]: T (2 v0 / 5 + T a0 / 20)."""
    T = np.asarray(duration, dtype=float)[:, None]
    return T * (0.4 * v0 + T * a0 / 20.0)
