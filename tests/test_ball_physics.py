"""The simple ball engine: flight, ground rebound (ITF), paddle contact, no penetration."""

import numpy as np
import pytest

from paddlecatch.ball.params import ITF_RESTITUTION, PhysicsConfig
from paddlecatch.ball.physics import (
    ContactEvent,
    Disc,
    closest_point_on_disc,
    predict_flight,
    step_ball,
)
from paddlecatch.ball.state import BallState
from paddlecatch.exceptions import ConfigError

CFG = PhysicsConfig()
R = CFG.ball_radius


def level_disc(z=0.5, v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), restitution=0.7, friction=0.0):
    return Disc(np.array([0.0, 0.0, z]), np.eye(3), np.array(v, float), np.array(w, float),
                0.09, 0.015, restitution, friction)


def test_flight_matches_discrete_and_analytic_parabola():
    p0, v0 = np.array([0.1, -0.2, 3.0]), np.array([1.5, 0.5, 2.0])
    path = predict_flight(BallState.at(p0, v0), 0.5, CFG)
    g, dt = CFG.g_world, CFG.dt
    n = np.arange(len(path))[:, None]
    # semi-implicit Euler in closed form: p_n = p0 + n dt v0 + g dt^2 n (n + 1) / 2
    discrete = p0 + n * dt * v0 + g * dt**2 * n * (n + 1) / 2
    assert np.abs(path[:, :3] - discrete).max() < 1e-12
    t = n * dt
    analytic = p0 + v0 * t + 0.5 * g * t**2
    # differs from the continuous parabola by g dt t / 2 only
    assert np.abs(path[:, :3] - analytic).max() <= 0.5 * CFG.gravity * dt * 0.5 + 1e-12
    assert np.allclose(path[1:, 3:6], v0 + g * t[1:], atol=1e-12)


def test_itf_restitution_constant():
    # dropped from 254 cm, a ball must rebound 135-147 cm: e = sqrt(h_r / h_d)
    assert np.sqrt(1.35 / 2.54) <= ITF_RESTITUTION <= np.sqrt(1.47 / 2.54)


def test_ground_rebound_follows_itf_rule():
    # drop from 254 cm (bottom of the ball) and measure the apex of the first rebound
    state = BallState.at([0.0, 0.0, 2.54 + R], [0.0, 0.0, 0.0])
    bounced, apex = False, 0.0
    for _ in range(3000):
        res = step_ball(state, None, CFG)
        state = res.state
        bounced |= res.ground_event == ContactEvent.BOUNCE
        if bounced:
            apex = max(apex, state.p_world[2] - R)
            if state.v_world[2] < 0:
                break
    assert bounced
    assert 1.35 <= apex <= 1.47


def test_ball_rests_on_ground_without_jitter():
    state = BallState.at([0.0, 0.0, R + 0.05], [0.0, 0.0, 0.0])
    for _ in range(3000):
        state = step_ball(state, None, CFG).state
        assert state.p_world[2] >= R - 1e-12
    assert abs(state.v_world[2]) < 1e-9


@pytest.mark.parametrize("speed", [0.02, 0.05, 0.09])
def test_slow_impact_is_absorbed(speed):
    disc = level_disc()
    top = 0.5 + 0.0075
    state = BallState.at([0.0, 0.0, top + R + 1e-5], [0.0, 0.0, -speed])
    res = step_ball(state, disc, CFG)
    assert res.paddle_event == ContactEvent.STICK
    # takes the paddle's normal velocity (0) and stays on the face
    assert abs(res.state.v_world[2]) < 1e-12
    assert res.state.p_world[2] == pytest.approx(top + R, abs=1e-12)


@pytest.mark.parametrize("speed", [0.2, 1.0, 3.0])
def test_fast_impact_bounces_with_paddle_restitution(speed):
    disc = level_disc(restitution=0.7)
    top = 0.5 + 0.0075
    state = BallState.at([0.0, 0.0, top + R + 1e-5], [0.0, 0.0, -speed])
    res = step_ball(state, disc, CFG)
    assert res.paddle_event == ContactEvent.BOUNCE
    u_before = -speed - CFG.gravity * CFG.dt
    assert res.state.v_world[2] == pytest.approx(-0.7 * u_before, rel=1e-9)


def test_moving_paddle_absorbs_in_its_frame():
    # paddle rising at 2 m/s meets a ball falling at 2 m/s: relative 4 m/s -> bounce;
    # paddle falling at 1.97 m/s under a ball falling at 2 m/s: relative 0.03 -> stick
    top = 0.5 + 0.0075
    state = BallState.at([0.0, 0.0, top + R + 1e-6], [0.0, 0.0, -2.0])
    res = step_ball(state, level_disc(v=(0, 0, -1.97)), CFG)
    assert res.paddle_event == ContactEvent.STICK
    assert res.state.v_world[2] == pytest.approx(-1.97, abs=1e-12)
    res = step_ball(state, level_disc(v=(0, 0, 2.0)), CFG)
    assert res.paddle_event == ContactEvent.BOUNCE


def test_paddle_pulling_away_does_not_glue_the_ball():
    # ball resting on the face, paddle drops faster than the ball falls: no impulse
    top = 0.5 + 0.0075
    state = BallState.at([0.0, 0.0, top + R], [0.0, 0.0, 0.0])
    res = step_ball(state, level_disc(v=(0, 0, -0.5)), CFG)
    assert res.paddle_event == ContactEvent.NONE
    assert res.state.v_world[2] == pytest.approx(-CFG.gravity * CFG.dt)


def test_rim_contact_normal_is_radial():
    disc = level_disc()
    c, n, d = closest_point_on_disc(np.array([0.09 + 0.02, 0.0, 0.0 + 0.5]), disc)
    assert np.allclose(n, [1.0, 0.0, 0.0])
    assert d == pytest.approx(0.02)
    assert np.allclose(c, [0.09, 0.0, 0.5])


def test_no_penetration_against_moving_tilted_disc():
    rng = np.random.default_rng(7)
    for trial in range(60):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0, np.pi)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        Rm = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
        v_disc = rng.normal(scale=2.0, size=3)
        w_disc = rng.normal(scale=3.0, size=3)
        p_disc = np.array([0.0, 0.0, 0.6])
        state = BallState.at(p_disc + rng.normal(scale=0.06, size=3) + [0, 0, 0.1],
                             rng.normal(scale=3.0, size=3))
        for k in range(200):
            disc = Disc(p_disc + v_disc * k * 1e-3, Rm, v_disc, w_disc, 0.09, 0.015, 0.7,
                        rng.uniform(0, 0.8))
            res = step_ball(state, disc, CFG)
            state = res.state
            _, _, dist = closest_point_on_disc(state.p_world, disc)
            assert dist >= R - 1e-9, f"trial {trial} step {k}: penetration {R - dist}"
            assert state.p_world[2] >= R - 1e-12


def test_friction_makes_a_sliding_ball_roll_without_gaining_energy():
    disc = level_disc(friction=0.5)
    top = 0.5 + 0.0075
    state = BallState.at([0.0, 0.0, top + R], [0.5, 0.0, 0.0])
    m, k = CFG.ball_mass, CFG.ball_inertia_factor

    def energy(s):
        return 0.5 * m * s.v_world @ s.v_world + 0.5 * k * m * R**2 * s.w_world @ s.w_world

    e0 = energy(state)
    for _ in range(300):
        state = step_ball(state, disc, CFG).state
        state = state._replace(p_world=np.array([0.0, 0.0, state.p_world[2]]))  # stay on the face
    slip = state.v_world + np.cross(state.w_world, [0.0, 0.0, -R])
    assert np.linalg.norm(slip[:2]) < 1e-6  # rolling without slip
    assert state.v_world[0] == pytest.approx(0.5 / (1 + k), rel=1e-3)  # v = v0 / (1 + k)
    assert energy(state) <= e0 + 1e-12


def test_drag_is_off_by_default_and_gives_terminal_velocity():
    assert CFG.drag_per_mass == 0.0
    cfg = PhysicsConfig(drag=True)
    state = BallState.at([0.0, 0.0, 500.0], [0.0, 0.0, 0.0])
    path = predict_flight(state, 12.0, cfg)
    v_terminal = np.sqrt(cfg.gravity / cfg.drag_per_mass)
    assert abs(path[-1, 5]) == pytest.approx(v_terminal, rel=1e-3)


def test_bad_physics_parameters_name_the_field():
    with pytest.raises(ConfigError, match="physics.stickiness"):
        PhysicsConfig(stickiness=-1.0)
    with pytest.raises(ConfigError, match="physics.ball_radius"):
        PhysicsConfig(ball_radius=float("nan"))


@pytest.mark.parametrize("a_down, h", [(0.0, 0.12), (5.0, 0.12), (8.8, 0.05)])
def test_a_face_giving_slower_than_gravity_meets_the_ball_at_the_analytic_speed(a_down, h):
    """A ball released at rest h above a level face that accelerates downward at
    a < g from rest reaches it with relative speed sqrt(2 (g - a) h) - the bound
    behind "a soft catch needs the face to give faster than gravity"
    (paddlecatch.robot.capability) - and bounces when that exceeds the stickiness."""
    top0 = 0.5 + 0.0075
    dt = CFG.dt
    state = BallState.at([0.0, 0.0, top0 + R + h], [0.0, 0.0, 0.0])
    for k in range(2000):
        t = (k + 1) * dt  # the disc's state at the end of the step
        disc = level_disc(z=0.5 - 0.5 * a_down * t * t, v=(0.0, 0.0, -a_down * t))
        res = step_ball(state, disc, CFG)
        state = res.state
        if res.paddle_event != ContactEvent.NONE:
            break
    u_n = -res.u_paddle[2]
    want = np.sqrt(2.0 * (CFG.gravity - a_down) * h)
    assert u_n == pytest.approx(want, rel=0.02, abs=2 * CFG.gravity * dt)
    assert (res.paddle_event == ContactEvent.BOUNCE) == (u_n > CFG.stickiness)


@pytest.mark.parametrize("slip", [0.3, 0.5, 0.8])
def test_a_ball_sliding_in_over_the_rim_at_its_apex_grazes_the_edge_and_bounces(slip):
    """A level face waiting at a lob's apex height, the ball arriving sideways at
    ``slip`` to land 2 mm inside the rim with no normal speed (its apex there): rising
    to that height beside the disc, it first touches the disc's edge, early, and that
    contact bounces - a side landing is no way around a face that cannot give."""
    R_disc, half, inset, T = 0.09, 0.0075, 0.002, 0.2
    z_face = 1.0

    def ball_at(t):  # t relative to the planned landing, apex there
        p = [-(R_disc - inset) + slip * t, 0.0, z_face + half + R - 0.5 * CFG.gravity * t * t]
        return np.array(p), np.array([slip, 0.0, -CFG.gravity * t])

    state = BallState.at(*ball_at(-T))
    disc = Disc(np.array([0.0, 0.0, z_face]), np.eye(3), np.zeros(3), np.zeros(3), R_disc,
                2 * half, 0.7, 0.0)
    first = None
    for k in range(int(T / CFG.dt) + 50):
        res = step_ball(state, disc, CFG)
        state = res.state
        if res.paddle_event != ContactEvent.NONE:
            first = (-T + (k + 1) * CFG.dt, res.paddle_event)
            break
    assert first is not None
    t_first, event = first
    assert t_first < -0.005  # before the planned landing: the edge, not the face
    assert event == ContactEvent.BOUNCE
