"""One 1 ms step of the world after the controller's command, compiled in one call.

What :func:`paddlecatch.episode.run_episode` does between two controller ticks
(its module docstring, steps 2-3): the arm integrates ``q + dq dt``, the
paddle's pose comes from the forward kinematics there
(:func:`paddlecatch.control.kernels.fk_into`), its velocity over the tick is
the mean linear velocity and the angular ``J_w dq``, and the ball advances
against it (:func:`paddlecatch.ball.kernels.step_ball_kernel`). The same
kernels, composed here so that a tick pays one compiled call instead of a
dozen small numpy ones; ``tests/test_kernels.py`` checks it against the
composition of :meth:`CatchSystem.arm_at` and
:func:`paddlecatch.ball.kernels.step_ball_fast`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from paddlecatch.ball.kernels import _NO_BODY, physics_args, step_ball_kernel, step_result
from paddlecatch.ball.physics import StepResult
from paddlecatch.ball.state import BallState
from paddlecatch.control import kernels as K
from paddlecatch.control.tracking import ArmKinematics
from paddlecatch.identity_cache import by_identity
from paddlecatch.planning.system import CatchSystem


@njit(cache=True, nogil=True, error_model="numpy")
def _world_step(q, dq, face, p_tip_prev, p_ball, v_ball, w_ball, q_new, p_tip, R_face, J, v_tip,
                w_tip, ball_out, Rp, pp, R7, p7, work, d_radius, d_thickness, d_e, d_mu, dt, g,
                k_drag, r, e_ground, mu_ground, rest_speed, stickiness, k_inertia):
    """Fills q_new, the paddle's pose (p_tip, R_face, J) at q_new and its velocity
    (v_tip, w_tip), and ``ball_out`` (5, 3) with the ball step's new p, v, w and its
    contact's u_paddle, n_paddle; returns its paddle event, ground event and raw
    gap (the arrays are written, not returned: returning a new array from
    compiled code costs more than this whole step)."""
    for j in range(7):
        q_new[j] = q[j] + dt * dq[j]
    K.fk_into(q_new, Rp, pp, R7, p7, face, work, p_tip, R_face, J)
    for r3 in range(3):
        v_tip[r3] = (p_tip[r3] - p_tip_prev[r3]) / dt
        w = 0.0
        for j in range(7):
            w += J[3 + r3, j] * dq[j]
        w_tip[r3] = w
    p, v, w, paddle_event, ground_event, gap, u, n, _, _, _ = step_ball_kernel(
        p_ball, v_ball, w_ball, True, p_tip, R_face, v_tip, w_tip, d_radius, d_thickness, d_e,
        d_mu, *_NO_BODY, dt, g, k_drag, r, e_ground, mu_ground, rest_speed, stickiness,
        k_inertia)
    for r3 in range(3):
        ball_out[0, r3], ball_out[1, r3], ball_out[2, r3] = p[r3], v[r3], w[r3]
        ball_out[3, r3], ball_out[4, r3] = u[r3], n[r3]
    return paddle_event, ground_event, gap


@by_identity
def _constants(system: CatchSystem) -> tuple:
    """The kernel's arguments that do not change: the robot's kinematics and scratch
    space, the paddle, the physics (computed once per system)."""
    kin, paddle = system.kinematics, system.robot.paddle
    return (kin.R_parent_joint, kin.p_parent_joint, kin.R_link7_tip, kin.p_link7_tip,
            system.fk_work, paddle.radius, paddle.thickness, paddle.restitution, paddle.friction,
            *physics_args(system.physics))


class WorldStep(NamedTuple):
    """The world one step on: the arm at ``q`` [rad] (its kinematics ``arm``, a batch of
    one), the paddle's velocity over the step (``v_tip`` [m/s], ``w_tip`` [rad/s],
    world frame) and the ball's step against it."""

    q: np.ndarray
    arm: ArmKinematics
    v_tip: np.ndarray
    w_tip: np.ndarray
    ball: StepResult


def world_step(system: CatchSystem, q: np.ndarray, dq: np.ndarray, face: float,
               arm: ArmKinematics, ball: BallState) -> WorldStep:
    """Advance the arm at ``q`` [rad] (kinematics ``arm``) by the command ``dq`` [rad/s]
    and the ball ``ball`` by one ``system.physics.dt`` against the paddle (face
    +1 / -1)."""
    q_new, p, R, J = np.empty(7), np.empty(3), np.empty((3, 3)), np.empty((6, 7))
    v_tip, w_tip, out = np.empty(3), np.empty(3), np.empty((5, 3))
    pe, ge, gap = _world_step(q, dq, face, arm.p_world_tip[0], ball.p_world, ball.v_world,
                              ball.w_world, q_new, p, R, J, v_tip, w_tip, out, *_constants(system))
    p_b, v_b, w_b, u, n = out[0], out[1], out[2], out[3], out[4]  # views, never written again
    step = step_result(p_b, v_b, w_b, pe, ge, gap, u, n)
    return WorldStep(q_new, ArmKinematics(p[None], R[None], J[None]), v_tip, w_tip, step)


__all__ = ["WorldStep", "world_step"]
