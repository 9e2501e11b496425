"""The estimate through the contacts the paddle feels (sensing/face_contact.py): a bounce
against the analytic flight after it, a ball at rest on the face, the map's Jacobian."""

import numpy as np
import pytest

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.physics import ContactEvent, Disc, step_ball
from paddlecatch.ball.restitution import face_curve
from paddlecatch.ball.state import BallState
from paddlecatch.sensing.camera import CameraConfig
from paddlecatch.sensing.camera_sensor import CameraSensor
from paddlecatch.sensing.estimator import EstimatorConfig
from paddlecatch.sensing.face_contact import FaceContact, _impact, apply_contact

PHYS = PhysicsConfig()  # no drag: the flight after the bounce is a parabola
G = PHYS.g_world
R_BALL, THICK = PHYS.ball_radius, 0.015
STANDOFF = R_BALL + 0.5 * THICK
E = 0.7


def tilted(angle_rad):
    """A face frame tilted about x by ``angle_rad``: its z the face's normal."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def contact_of(t, disc):
    return FaceContact(t, disc, R_BALL, PHYS.stickiness)


def world(p0, v0, disc, duration):
    """The world's ball (its numpy engine) against ``disc`` (still): per 1 ms tick the
    state and whether the face touched the ball in the tick that ended there."""
    ball = BallState.at(p0, v0)
    states, felt = [ball], [False]
    for _ in range(round(duration / PHYS.dt)):
        step = step_ball(ball, disc, PHYS)
        ball = step.state
        states.append(ball)
        felt.append(step.paddle_event != ContactEvent.NONE or step.paddle_gap_raw <= 0.0)
    return states, felt


def run(states, felt, disc, camera, feel=True):
    """A camera sensor along the world's ball, told of each felt contact (``feel``)."""
    sensor = CameraSensor(camera, EstimatorConfig(drag=False), PHYS)
    out = []
    for k, (ball, touched) in enumerate(zip(states, felt)):
        t = k * PHYS.dt
        if touched and feel:
            sensor.felt(contact_of(t, disc))
        out.append(sensor.observe(t, ball.p_world, ball.v_world))
    return sensor, np.array([o.p_world for o in out]), np.array([o.v_world for o in out])


DISC = Disc(np.array([0.5, 0.0, 0.4]), tilted(0.2), np.zeros(3), np.zeros(3), 0.09, THICK,
            E, 0.0)
# falls onto the tilted face from 20 cm above its centre, moving across it
P0, V0 = DISC.p_world + np.array([-0.05, 0.0, 0.2]), np.array([0.3, 0.1, 0.0])


def test_the_estimate_goes_on_through_a_bounce_as_the_analytic_flight_after_it():
    states, felt = world(P0, V0, DISC, 0.45)
    k_c = felt.index(True)
    assert not any(felt[k_c + 1:])  # one bounce, then the ball flies off the face
    # the analytic flight after the bounce: from the contact's state, the parabola
    b = states[k_c]
    n = DISC.R_world[:, 2]
    u_in = float((states[k_c - 1].v_world + G * PHYS.dt) @ n)  # its flight step, then the face
    assert float(b.v_world @ n) == pytest.approx(-E * u_in, rel=1e-9)  # the world bounced it
    ts = (np.arange(len(states)) - k_c) * PHYS.dt
    after = ts > 0.0
    p_ana = b.p_world + np.outer(ts, b.v_world) + 0.5 * np.outer(ts**2 + ts * PHYS.dt, G)
    v_ana = b.v_world + np.outer(ts, G)
    camera = CameraConfig(noise_m=1e-6, latency_s=0.02)
    sensor, p_est, v_est = run(states, felt, DISC, camera)
    # from the tick after the contact on - while the frames in flight are still all
    # from before it - the estimate is the new flight
    err_p = np.linalg.norm(p_est[after] - p_ana[after], axis=1)
    err_v = np.linalg.norm(v_est[after] - v_ana[after], axis=1)
    assert np.max(err_p) < 1e-4 and np.max(err_v) < 2e-3
    assert sensor.filter.gated == 0 and sensor.filter.resets == 0
    # told nothing of the contact, the filter loses the ball: its prediction flies on
    # through the face until the gate restarts it
    blind, p_blind, _ = run(states, felt, DISC, camera, feel=False)
    seen = after & ~np.isnan(p_blind[:, 0])
    assert np.max(np.linalg.norm(p_blind[seen] - p_ana[seen], axis=1)) > 0.01
    assert blind.filter.resets >= 1


def test_a_noisy_estimate_through_a_bounce_stays_within_its_covariance():
    states, felt = world(P0, V0, DISC, 0.45)
    k_c = felt.index(True)
    nees = []
    for seed in range(20):
        sensor, p_est, v_est = run(states, felt, DISC, CameraConfig(seed=seed))
        k = len(states) - 1
        P = sensor.covariance_now(k * PHYS.dt)
        e = np.concatenate([p_est[k] - states[k].p_world, v_est[k] - states[k].v_world])
        nees.append(float(e @ np.linalg.solve(P, e)))
        # right after the bounce, the frames still from before it: the estimate is as
        # good as it was before the contact (millimetres, centimetres per second)
        j = k_c + 10
        assert np.linalg.norm(p_est[j] - states[j].p_world) < 8e-3
        assert np.linalg.norm(v_est[j] - states[j].v_world) < 0.1
    assert 1.0 < float(np.mean(nees)) < 12.0  # 6 dof: consistent (and not overconfident)


def test_a_ball_at_rest_on_the_face_stays_on_it_and_the_filter_stays_honest():
    level = Disc(np.array([0.5, 0.0, 0.4]), np.eye(3), np.zeros(3), np.zeros(3), 0.09, THICK,
                 E, 0.0)
    p0 = level.p_world + np.array([0.0, 0.0, STANDOFF + 0.002])  # 2 mm above the face
    states, felt = world(p0, np.array([0.02, 0.0, 0.0]), level, 1.5)
    assert all(felt[100:])  # the ball sticks: the face feels it every tick
    sensor, p_est, v_est = run(states, felt, level, CameraConfig(seed=4))
    late = slice(500, None)
    p_true = np.array([s.p_world for s in states])
    # along the normal the face holds it: the estimate is on the face...
    assert np.max(np.abs(p_est[late, 2] - p_true[late, 2])) < 1e-3
    # ... and the filter keeps the constraint's own error, it does not average the
    # ticks into microns (which would make it deaf to the face moving)
    P = sensor.covariance_now(1.5)
    assert np.sqrt(P[2, 2]) >= EstimatorConfig().contact_sigma_p * 0.99
    # across the face the 3 mm frames, averaged: well under a centimetre per second
    assert np.sqrt(np.mean(np.sum((v_est[late, :2] - 0.02 * np.array([1.0, 0.0])) ** 2,
                                  axis=1))) < 0.01
    assert sensor.filter.gated <= 2 and sensor.filter.resets == 0


def test_a_contact_felt_between_the_first_frames_is_not_fitted_through():
    states, felt = world(P0, V0, DISC, 0.45)
    k_c = felt.index(True)
    # the camera first sees the ball 15 ms before the bounce: its start straddles it
    camera = CameraConfig(noise_m=1e-6, latency_s=0.0, first_seen_s=(k_c - 15) * PHYS.dt)
    _, p_est, v_est = run(states, felt, DISC, camera)
    k = len(states) - 1
    assert np.linalg.norm(p_est[k] - states[k].p_world) < 1e-3
    assert np.linalg.norm(v_est[k] - states[k].v_world) < 0.02


@pytest.mark.parametrize("speed", [0.05, 0.5, 3.0, 9.0])
def test_the_impact_jacobian_matches_finite_differences(speed):
    curve = face_curve("rigid", 0.7)  # e falls with the speed: its slope counts
    n = tilted(0.3)[:, 2]
    disc = Disc(np.zeros(3), tilted(0.3), np.array([0.1, 0.0, 0.2]), np.zeros(3), 0.09, THICK,
                curve, 0.0)
    contact = FaceContact(0.0, disc, R_BALL, PHYS.stickiness)
    v_face = disc.v_world
    v = v_face - speed * n + np.array([0.2, -0.1, 0.05])
    _, s, f, bounced = _impact(v, v_face, n, contact)
    assert bounced == (s >= PHYS.stickiness)
    J = np.eye(3) - f * np.outer(n, n)
    h = 1e-6
    J_fd = np.column_stack([(_impact(v + h * e, v_face, n, contact)[0]
                             - _impact(v - h * e, v_face, n, contact)[0]) / (2 * h)
                            for e in np.eye(3)])
    assert np.max(np.abs(J - J_fd)) < 1e-5


def test_a_ball_off_the_rim_bounces_along_the_rims_normal():
    """A ball that hits the disc's edge: the world's normal there, not the face's."""
    level = Disc(np.array([0.5, 0.0, 0.4]), np.eye(3), np.zeros(3), np.zeros(3), 0.09, THICK,
                 E, 0.0)
    p0 = level.p_world + np.array([0.09 + 0.02, 0.0, 0.15])  # 2 cm outside the rim
    states, felt = world(p0, np.array([0.0, 0.0, 0.0]), level, 0.3)
    k_c = felt.index(True)
    b = states[k_c]
    assert abs(b.v_world[0]) > 0.2  # the rim threw it sideways
    sensor, _, v_est = run(states, felt, level, CameraConfig(noise_m=1e-6))
    j = k_c + 5
    assert np.linalg.norm(v_est[j] - states[j].v_world) < 0.01
    assert sensor.filter.resets == 0


def test_a_ball_leaving_the_face_keeps_its_velocity():
    disc = Disc(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), 0.09, THICK, E, 0.0)
    contact = FaceContact(0.0, disc, R_BALL, PHYS.stickiness)
    x = np.array([0.01, 0.0, STANDOFF + 0.003, 0.1, 0.0, 0.4])
    P = np.eye(6) * 1e-4
    x_new, P_new = apply_contact(x, P, contact, 5e-4, 0.03)
    assert x_new[2] == pytest.approx(STANDOFF, abs=1e-12)  # on the face...
    np.testing.assert_allclose(x_new[3:6], x[3:6], atol=1e-12)  # ... and still leaving
    assert P_new[2, 2] == pytest.approx(5e-4**2, rel=1e-9)
