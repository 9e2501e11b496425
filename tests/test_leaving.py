"""The estimate read against the face: has the ball left it, and the face closing on it again."""

import numpy as np
import pytest

from paddlecatch.sensing.leaving import LEAVE_SIGMAS, Reclosing, left_face

N = np.array([0.0, 0.0, 1.0])
ON = np.array([0.3, 0.1, 0.5])  # where a resting ball's centre is
STILL = np.zeros(3)
P_SMALL = np.eye(3) * 0.01**2  # the estimate's velocity to 1 cm/s
G = np.array([0.0, 0.0, -9.81])


def _left(p, v, P=P_SMALL, v_face=STILL):
    return left_face(p, v, P, ON, v_face, N, G, stickiness=0.1, separation_m=0.015)


def test_a_ball_at_rest_or_pressed_into_the_face_has_not_left():
    assert not _left(ON, STILL)
    assert not _left(ON - 0.002 * N, np.array([0.5, 0.0, -0.3]))  # across, and into it
    assert not _left(ON + 0.01 * N, 0.09 * N)  # slower than the stickiness, within 1.5 cm


def test_a_ball_moving_off_high_enough_has_left():
    assert _left(ON, 0.7 * N)  # the bounce of a 1 m/s touch, at the touch itself: 2.5 cm
    # relative to the face: a face rising as fast does not lose it
    assert not _left(ON, 0.7 * N, v_face=0.7 * N)
    assert _left(ON, STILL, v_face=-0.6 * N)  # a face falling away from the ball
    # a hop under 1.5 cm high (0.54 m/s) comes back: the catcher rides on through it
    assert not _left(ON, 0.5 * N) and _left(ON, 0.56 * N)
    assert _left(ON + 0.005 * N, 0.5 * N)  # already 5 mm off: 1.8 cm
    # a face that is not under the ball (vertical: gravity along it) loses it at once
    side = np.array([1.0, 0.0, 0.0])
    assert left_face(ON, 0.2 * side, P_SMALL, ON, STILL, side, G, 0.1, 0.015)


def test_an_uncertain_estimate_must_move_off_by_more_than_its_sigmas():
    sigma = 0.25  # a 0.7 m/s bounce rises 2.5 cm, but within 3 sigmas of this estimate
    P = np.eye(3) * sigma**2
    assert not _left(ON, 0.9 * LEAVE_SIGMAS * sigma * N, P)
    assert _left(ON, 1.1 * LEAVE_SIGMAS * sigma * N, P)


def test_a_ball_far_off_the_face_has_left():
    assert _left(ON + 0.016 * N, STILL)
    assert not _left(ON + 0.014 * N, STILL)


def test_reclosing_keeps_the_distance_then_closes_at_its_speed():
    r = Reclosing(1.0, 0.004, 0.075, 0.015)
    p, v = np.array([0.3, 0.1, 0.6]), np.array([0.2, 0.0, 0.5])
    # at first the belief is the gap short of the estimate: the face stays where it is
    p0, v0 = r.belief(1.0, p, v, N)
    assert np.allclose(p0, p - 0.004 * N) and np.allclose(v0, v + 0.075 * N)
    # the gap closes at the speed; past the estimate (it may be short of the true ball)...
    p1, _ = r.belief(1.1, p, v, N)
    assert p1 @ N - p @ N == pytest.approx(0.075 * 0.1 - 0.004)
    # ... up to the limit, where it stops closing
    p2, v2 = r.belief(2.0, p, v, N)
    assert np.allclose(p2, p + 0.015 * N) and np.allclose(v2, v)
    assert Reclosing(1.0, -0.003, 0.075, 0.015).gap_m == 0.0  # a ball in the face: no gap
