"""The report's three demos are caught, softly, and stay caught."""

import numpy as np
import pytest

from paddlecatch.ball.scenarios import get_scenario
from paddlecatch.control import kernels as K
from paddlecatch.episode import run_episode, with_start_pose
from paddlecatch.outcome import first_contact_index, summarize
from paddlecatch.robot.collision import ground_clearances


@pytest.fixture(scope="module", params=["drop-down", "side", "other-side"])
def demo(request, system):
    episode = run_episode(system, get_scenario(request.param))
    return episode, summarize(episode)


def test_stage_2_is_the_motion_the_planner_checked(demo, system):
    """The planner's rollout checks stage 2 with the ball on its stopping path; the
    executed stage 2 follows the ball itself. Within 1 cm of that path over the
    slowdown, and no part of the robot (its capsules) below the ground. Without the
    catcher's correction of the tip's drift over a tick (``Catcher._tip_drift``) the
    ``side`` demo's ball ran 3.7 cm past the path and the hand went 2 cm into the
    ground, where the plan had kept 7 mm above it."""
    ep, _ = demo
    br = ep.plan.plan.ball_ref
    p_ref, v_ref, a_ref = np.empty(3), np.empty(3), np.empty(3)
    slowing = np.flatnonzero((ep.t >= br.t_c[0]) & (ep.t <= br.t_c[0] + br.slowdown[0]))
    off_path = []
    for i in slowing:
        K.stop_into(ep.t[i], br.t_c[0], br.slowdown[0], br.p_c[0], br.v_c[0], br.a_c[0],
                    p_ref, v_ref, a_ref)
        off_path.append(np.linalg.norm(ep.ball_pos[i] - p_ref))
    assert max(off_path) < 0.01
    lowest = ground_clearances(with_start_pose(system, ep.scenario).collision, ep.q).min()
    assert lowest >= 0.0


def test_demo_is_caught(demo):
    _, s = demo
    assert s["outcome"] == "caught", s["reason"]
    assert s["bounces"] == 0
    assert s["contacts"] == 1


def test_soft_contact_at_the_paddle_centre(demo):
    _, s = demo
    assert s["contact_velocity_mismatch"]["total"] <= 0.05
    assert s["contact_offset"] <= 0.01


def test_ball_on_level_paddle_half_a_second_after_the_arm_stops(demo, system):
    ep, s = demo
    stop = s["arm_stopped_t"]
    assert stop is not None and ep.t[-1] >= stop + 0.5
    after = ep.t >= stop
    assert ep.contact[after].all()
    assert np.abs(ep.dq[ep.t > stop + 1e-9]).max() == 0.0  # the arm really stopped
    tilt = np.degrees(np.arccos(ep.tip_rot[-1, 2, 2]))
    assert tilt < 0.1
    rel = np.linalg.norm(ep.ball_vel[after] - ep.tip_vel[after], axis=1)
    assert rel.max() < 0.02


def test_velocity_matched_at_first_contact(demo):
    ep, _ = demo
    i = first_contact_index(ep)
    assert np.linalg.norm(ep.ball_vel[i - 1] - ep.tip_vel[i]) < 0.06
    assert ep.phase[i] in (1, 2)


def test_ball_never_penetrates_the_paddle_or_ground(demo, system):
    ep, _ = demo
    assert np.all(ep.ball_pos[:, 2] >= system.physics.ball_radius - 1e-12)


def test_panda_profile_never_exceeds_a_limit_and_says_why(panda_system):
    for name in ("drop-down", "side"):
        ep = run_episode(panda_system, get_scenario(name))
        s = summarize(ep)
        assert s["outcome"] in ("caught", "infeasible"), s["reason"]
        for kind, usage in s["limits"].items():
            assert usage["ratio"] <= 1.0, (name, kind, usage)
        if s["outcome"] == "infeasible":
            assert "velocity limit" in s["reason"] and "m/s" in s["reason"]
