"""The ball against the robot's body (capsules): restitution, friction, the part's
motion, no penetration, and the compiled step equal to the numpy one."""

import numpy as np
import pytest

from paddlecatch.ball.kernels import step_ball_fast
from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.physics import NO_PART, Body, ContactEvent, step_ball
from paddlecatch.ball.state import BallState

CFG = PhysicsConfig()
R = CFG.ball_radius


def vertical_capsule(radius=0.05, v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), e=0.7, mu=0.0):
    """One capsule standing on the z axis from z = 0.2 to 0.6."""
    v = np.array([v], float)
    return Body(np.array([[0.0, 0.0, 0.2]]), np.array([[0.0, 0.0, 0.6]]), np.array([radius]),
                v.copy(), v.copy(), np.array([w], float), e, mu)


def _throw(state, body, steps=400, cfg=CFG):
    events, parts, gaps = [], [], []
    for _ in range(steps):
        res = step_ball(state, None, cfg, body)
        state = res.state
        events.append(res.body_event)
        parts.append(res.body_part)
        gaps.append(res.body_gap_raw)
    return state, events, parts, gaps


def test_ball_bounces_off_a_still_capsule_with_the_body_restitution():
    cfg = PhysicsConfig(gravity=0.0)
    body = vertical_capsule(e=cfg.robot_restitution)
    state = BallState.at([0.5, 0.0, 0.4], [-3.0, 0.0, 0.0])
    state, events, parts, _ = _throw(state, body, 400, cfg)
    assert events.count(ContactEvent.BOUNCE) == 1
    assert set(parts) == {NO_PART, 0}
    # a head-on hit: the normal velocity reverses and shrinks by e
    assert state.v_world[0] == pytest.approx(3.0 * cfg.robot_restitution, abs=1e-9)
    assert abs(state.v_world[1]) < 1e-12 and abs(state.v_world[2]) < 1e-12


def test_no_penetration_of_the_body_ever():
    rng = np.random.default_rng(5)
    body = vertical_capsule()
    for _ in range(30):
        p0 = np.array([rng.uniform(0.3, 0.6), rng.uniform(-0.2, 0.2), rng.uniform(0.2, 0.8)])
        v0 = np.array([-rng.uniform(2.0, 8.0), rng.uniform(-1, 1), rng.uniform(-1, 2)])
        state = BallState.at(p0, v0)
        for _ in range(300):
            state = step_ball(state, None, CFG, body).state
            s = np.clip(state.p_world[2], 0.2, 0.6)
            d = np.linalg.norm(state.p_world - np.array([0.0, 0.0, s]))
            assert d >= 0.05 + R - 1e-9


def test_moving_capsule_hits_a_resting_ball():
    # a link swung at 2 m/s into a ball floating at rest (no gravity): the ball leaves
    # at (1 + e) times the link's speed along the normal
    cfg = PhysicsConfig(gravity=0.0)
    body = vertical_capsule(v=(2.0, 0.0, 0.0))
    state = BallState.at([0.05 + R + 1e-4, 0.0, 0.4], [0.0, 0.0, 0.0])
    res = step_ball(state, None, cfg, body._replace(a_world=body.a_world + [[0.002, 0, 0]],
                                                     b_world=body.b_world + [[0.002, 0, 0]]))
    assert res.body_event == ContactEvent.BOUNCE
    assert res.state.v_world[0] == pytest.approx(2.0 * (1.0 + cfg.robot_restitution), abs=1e-9)


def test_a_spinning_link_drags_the_ball_by_friction():
    # the capsule turns about its axis: its surface moves tangentially, and friction
    # gives the ball a sideways velocity (none without friction)
    cfg = PhysicsConfig(gravity=0.0)
    w = (0.0, 0.0, 20.0)
    state = BallState.at([0.2, 0.0, 0.4], [-2.0, 0.0, 0.0])
    without = _throw(state, vertical_capsule(w=w, mu=0.0), 200, cfg)[0]
    with_mu = _throw(state, vertical_capsule(w=w, mu=0.4), 200, cfg)[0]
    assert abs(without.v_world[1]) < 1e-12
    # the surface moves at w r = 1 m/s along +y at the contact point (x > 0)
    assert with_mu.v_world[1] > 0.05
    assert with_mu.w_world[2] != 0.0


def test_slow_approach_is_absorbed_below_the_stickiness():
    cfg = PhysicsConfig(gravity=0.0)
    state = BallState.at([0.05 + R + 1e-5, 0.0, 0.4], [-0.5 * cfg.stickiness, 0.0, 0.0])
    res = step_ball(state, None, cfg, vertical_capsule())
    assert res.body_event == ContactEvent.STICK
    assert res.state.v_world[0] == pytest.approx(0.0, abs=1e-12)


def test_compiled_body_step_matches_numpy():
    rng = np.random.default_rng(11)
    C = 4
    for trial in range(40):
        a = rng.uniform(-0.3, 0.3, (C, 3)) + [0, 0, 0.5]
        b = a + rng.uniform(-0.2, 0.2, (C, 3))
        body = Body(a, b, rng.uniform(0.03, 0.07, C), rng.normal(0, 1, (C, 3)),
                    rng.normal(0, 1, (C, 3)), rng.normal(0, 5, (C, 3)), 0.7, 0.4)
        # a ball placed near the first capsule's middle, moving toward it
        mid = 0.5 * (a[0] + b[0])
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        p = mid + direction * (body.radius[0] + R + rng.uniform(-0.01, 0.01))
        state = BallState.at(p, -direction * rng.uniform(0.0, 4.0), rng.normal(0, 10, 3))
        want = step_ball(state, None, CFG, body)
        got = step_ball_fast(state, None, CFG, body)
        for x, y in zip(want.state, got.state):
            assert np.allclose(x, y, atol=1e-9), trial
        assert (got.body_event, got.body_part) == (want.body_event, want.body_part), trial
        assert got.body_gap_raw == pytest.approx(want.body_gap_raw, abs=1e-12)


@pytest.mark.parametrize("aim,struck", [("panda_link1", "panda_link1"),
                                        ("panda_link2", "panda_link2"),
                                        ("panda_link4", "panda_link3"),  # the elbow's near side
                                        ("panda_link5", None)])  # its capsule, not its hull
def test_a_ball_thrown_at_the_still_arm_bounces_off_the_link_it_strikes_as_in_mujoco(aim, struck):
    """Our engine (capsules) against MuJoCo (the collision meshes' convex hulls): a ball
    thrown horizontally at a link of the arm standing at the ready pose strikes the
    same link at about the same time and leaves in about the same direction. (The
    capsules contain the hulls, up to 5 cm proud of them where a link is not
    round; a capsule's touch is decided by the part's hull, so a ball that grazes
    link5's capsule and misses its hull flies on in both engines.)"""
    pytest.importorskip("mujoco")
    from paddlecatch.crosscheck import replay
    from paddlecatch.mujoco_world import world_for
    from paddlecatch.planning.system import CatchSystem
    from paddlecatch.robot.collision import capsules_world
    from paddlecatch.world_step import body_at, exact_body_step, world_step

    system = CatchSystem()
    cm, q = system.collision, system.q_start
    a, b = (x[0] for x in capsules_world(cm, q[None]))
    i = cm.index(aim)
    target = 0.5 * (a[i] + b[i])
    v0 = np.array([0.0, -3.0, 0.0])  # thrown from +y, level
    p0 = target - v0 * 0.15  # 0.45 m away: no gravity drop worth speaking of before the hit
    n = 300
    # ours: the arm held still (dq = 0), the ball against the whole robot
    ball, arm, body = BallState.at(p0, v0), system.arm_at(q), body_at(system, q)
    ours, parts = [ball.v_world], []
    for _ in range(n - 1):  # as the episode steps: capsules first, the part's hull decides
        moved = world_step(system, q, np.zeros(7), 1.0, arm, ball, body)
        step = moved.ball
        if step.body_gap_raw <= 0.0:
            step = exact_body_step(system, system.hulls, ball, q, np.zeros(7), 1.0, arm, moved,
                                   body)
        arm, body, ball = moved.arm, moved.body, step.state
        ours.append(ball.v_world)
        parts.append(cm.names[step.body_part] if step.body_part >= 0 else None)
    # MuJoCo
    world = world_for(system.robot.paddle, system.physics)
    t = np.arange(n) * system.physics.dt
    trace = replay(world, t, np.tile(q, (n, 1)), np.zeros((n, 7)), p0, v0, np.zeros(3))
    if struck is None:  # grazes the capsule, misses the part: no touch in either engine
        assert set(parts) == {None} and trace.touches == ()
        np.testing.assert_allclose(ours[-1], trace.v_ball[-1], atol=1e-6)
        return
    k_ours = next(k for k, p in enumerate(parts) if p is not None)
    k_mj, body_mj, _ = trace.touches[0]
    assert parts[k_ours] == body_mj == struck
    assert abs(k_ours + 1 - k_mj) <= 3  # ms
    v_ours, v_mj = ours[-1], trace.v_ball[-1]
    cos = v_ours @ v_mj / (np.linalg.norm(v_ours) * np.linalg.norm(v_mj))
    assert v_ours[1] > 0.3 and v_mj[1] > 0.3  # both bounced back toward +y
    assert cos > 0.9
    assert np.linalg.norm(v_ours) == pytest.approx(np.linalg.norm(v_mj), rel=0.2)
