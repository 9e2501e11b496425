"""Compiled (numba) ball flight with ground contact: the fast path of
:func:`paddlecatch.ball.physics.predict_flight` (same steps, same result to
1e-12; ``tests/test_kernels.py``)."""

from __future__ import annotations

import numpy as np
from numba import njit

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.state import BallState


@njit(cache=True, nogil=True, error_model="numpy")
def _flight(p, v, w, steps, dt, g, k_drag, r, e_ground, mu_ground, rest_speed, k_inertia):
    out = np.empty((steps + 1, 9))
    p, v, w = p.copy(), v.copy(), w.copy()
    for i in range(steps + 1):
        speed = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        out[i, 0:3] = p
        out[i, 3:6] = v
        out[i, 6] = -k_drag * speed * v[0]
        out[i, 7] = -k_drag * speed * v[1]
        out[i, 8] = -g - k_drag * speed * v[2]
        if i == steps:
            break
        # flight (semi-implicit Euler), drag from the velocity at the start of the step
        v[0] += -k_drag * speed * v[0] * dt
        v[1] += -k_drag * speed * v[1] * dt
        v[2] += (-g - k_drag * speed * v[2]) * dt
        p += v * dt
        if p[2] - r <= 0.0:
            # contact point velocity u = v + w x (-r n), n = +z
            u0, u1, u2 = v[0] - r * w[1], v[1] + r * w[0], v[2]
            if u2 < 0.0:
                dv_n = -u2 if -u2 < rest_speed else -(1.0 + e_ground) * u2
                v[2] += dv_n
                j0, j1 = -u0 / (1.0 + 1.0 / k_inertia), -u1 / (1.0 + 1.0 / k_inertia)
                j_norm = np.sqrt(j0 * j0 + j1 * j1)
                j_max = mu_ground * dv_n
                if j_norm > j_max:
                    j0, j1 = j0 * j_max / j_norm, j1 * j_max / j_norm
                v[0] += j0
                v[1] += j1
                # w -= (n x j) / (k r), n x j = (-j1, j0, 0)
                w[0] += j1 / (k_inertia * r)
                w[1] -= j0 / (k_inertia * r)
            p[2] = r
    return out


def predict_flight_fast(state: BallState, duration: float, cfg: PhysicsConfig) -> np.ndarray:
    """(N + 1, 9) rows [p, v, a] as :func:`paddlecatch.ball.physics.predict_flight`."""
    steps = int(round(duration / cfg.dt))
    return _flight(
        np.asarray(state.p_world, float), np.asarray(state.v_world, float),
        np.asarray(state.w_world, float), steps, cfg.dt, cfg.gravity, cfg.drag_per_mass,
        cfg.ball_radius, cfg.ground_restitution, cfg.ground_friction, cfg.rest_speed,
        cfg.ball_inertia_factor,
    )
