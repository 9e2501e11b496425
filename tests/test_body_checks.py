"""The planner keeps the robot's body out of the ball's way, out of itself and above the
ground; the episode and MuJoCo agree on what happens when it cannot."""


import numpy as np
import pytest

from paddlecatch.ball.scenarios import Scenario
from paddlecatch.ball.state import BallState
from paddlecatch.episode import run_episode
from paddlecatch.outcome import classify, summarize
from paddlecatch.planning.fast_rollout import fast_rollout
from paddlecatch.planning.intercept import accept, plan_intercept
from paddlecatch.planning.realtime import plan_realtime
from paddlecatch.robot.collision import capsules_world

FOLDED = np.array([0.0, -np.pi / 4, 0.0, -3.0, 0.0, 0.0, np.pi / 4])  # the disc inside link3
# leaning forward, elbow shut: link6 inside link0, the paddle side clear of the arm
FOREARM_FOLDED = np.array([0.0, 1.5, 0.0, -3.0, 0.0, np.pi / 2, np.pi / 4])


def _throw_at(system, part: str, speed: float = 3.0):
    """A level throw from +y at the middle of ``part`` (the arm at its start pose)."""
    cm = system.collision
    a, b = (x[0] for x in capsules_world(cm, system.q_start[None]))
    i = cm.index(part)
    target = 0.5 * (a[i] + b[i])
    v0 = np.array([0.0, -speed, 0.0])
    return BallState.at(target - v0 * 0.3 + np.array([0.0, 0.0, 0.5 * 9.81 * 0.09]), v0)


def test_the_planner_rejects_a_path_through_the_arm(system):
    """A ball thrown at link 3: no accepted intercept lets the ball reach the arm first,
    and an episode where it does is ``blocked`` by the link it strikes."""
    ball = _throw_at(system, "panda_link3")
    plan = plan_realtime(system, ball)
    # the straight throw passes the arm before any intercept would meet it: every later
    # candidate has link 3 in the ball's path (the exhaustive search checks each
    # candidate in turn; the real-time one may set some aside earlier, for contact lag)
    assert plan.plan is None
    exhaustive = plan_intercept(system, ball, rollout_fn=fast_rollout)
    assert exhaustive.counts["no_whip"] > 0 and exhaustive.counts["clear_of_ball_path"] == 0
    assert "ball's path" in exhaustive.reason
    ep = run_episode(system, Scenario("at-link3", "", tuple(ball.p_world), tuple(ball.v_world)))
    outcome, reason, _ = classify(ep)
    assert outcome == "blocked" and "panda_link3" in reason
    assert summarize(ep)["body_contact"]["part"] == "panda_link3"


def test_the_rollout_measures_the_ball_path_the_arm_blocks(system):
    """The same candidates unrolled with and without the ball's path: only with it do they
    fail ``clear_of_ball_path``, and their clearance is below the planner's."""
    from paddlecatch.ball.kernels import predict_flight_fast
    from paddlecatch.planning.candidates import make_candidates, references

    ball = _throw_at(system, "panda_link3")
    path = predict_flight_fast(ball, system.planner.horizon, system.physics)
    cands = make_candidates(system, path, 0.0, 0.0).candidates
    tip = system.robot.tip_pose(system.q_start)
    spline, ball_ref = references(system, cands, 0.0, tip.p_world_tip, tip.n_world)
    blind = fast_rollout(system, system.q_start, 0.0, cands.face, spline, ball_ref)
    seeing = fast_rollout(system, system.q_start, 0.0, cands.face, spline, ball_ref,
                          ball_path=path)
    assert np.all(np.isinf(blind.min_ball_clearance))
    assert not accept(system, seeing)["clear_of_ball_path"].any()
    assert np.all(seeing.min_ball_clearance < system.planner.ball_clearance)


def _drop_down_from(system, q0):
    """The drop-down's candidates unrolled (stages 1 and 2) with the arm starting at q0."""
    from paddlecatch.ball.kernels import predict_flight_fast
    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.planning.candidates import make_candidates, references

    ball = get_scenario("drop-down").initial_state()
    path = predict_flight_fast(ball, system.planner.horizon, system.physics)
    cands = make_candidates(system, path, 0.0, 0.0).candidates
    tip = system.robot.tip_pose(system.q_start)
    spline, ball_ref = references(system, cands, 0.0, tip.p_world_tip, tip.n_world)
    return fast_rollout(system, q0, 0.0, cands.face, spline, ball_ref)


@pytest.mark.parametrize("pose, check, record", [
    (FOLDED, "no_self_collision", "min_self_clearance"),  # the paddle in link 3
    (FOREARM_FOLDED, "no_arm_collision", "min_arm_clearance"),  # link 6 in link 0
])
def test_a_self_colliding_motion_is_rejected(system, pose, check, record):
    """A rollout that starts with the paddle folded into the arm, or the forearm into the
    base links, records the overlap, and the planner rejects it; from the ready pose the
    same check passes."""
    ready = _drop_down_from(system, system.q_start)
    assert accept(system, ready)[check].any()
    folded = _drop_down_from(system, pose)
    assert np.all(getattr(folded, record) < 0.0)
    assert not accept(system, folded)[check].any()


def test_the_forearm_pose_overlaps_only_in_the_arm_pairs(system):
    from paddlecatch.robot.collision import arm_clearances, self_clearances

    cm = system.collision
    assert arm_clearances(cm, FOREARM_FOLDED[None]).min() < -0.05  # measured -107 mm
    assert self_clearances(cm, FOREARM_FOLDED[None]).min() > system.planner.self_clearance


def test_planned_catches_keep_the_forearm_off_the_base(system):
    """The drop-down demo and toss seeds whose catches once folded link5 into link2
    (MuJoCo measured 8-21 mm of mesh overlap): the episodes now keep the capsules apart
    all the way (the capsules contain the meshes)."""
    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.robot.collision import arm_clearances

    for sc in (get_scenario("drop-down"), *(get_scenario("random", s, "toss") for s in (60, 153))):
        ep = run_episode(system, sc)
        assert classify(ep)[0] == "caught", sc.name
        assert arm_clearances(system.collision, ep.q[::4]).min() > 0.0, sc.name


def test_a_motion_below_the_ground_is_rejected(system):
    low = np.array([0.0, 1.4, 0.0, -0.5, 0.0, np.pi / 2, np.pi / 4])  # the disc's rim below z = 0
    result = _drop_down_from(system, low)
    assert np.all(result.min_robot_height < 0.0)
    assert not accept(system, result)["robot_above_ground"].any()


def test_the_ideal_arm_stays_in_its_joint_range_and_below_10x_speed(system):
    """Over the demos and human-like throws the ideal arm's accepted motions, as run,
    keep every joint inside Franka's range and under 10x its velocity limit."""
    from paddlecatch.ball.scenarios import NAMED_SCENARIOS, get_scenario

    lim = system.profile.limits
    for sc in [*NAMED_SCENARIOS.values(), *(get_scenario("random", s, "toss") for s in range(6))]:
        ep = run_episode(system, sc)
        assert np.all(ep.q >= lim.q_min - 1e-9) and np.all(ep.q <= lim.q_max + 1e-9), sc.name
        assert np.all(np.abs(ep.dq) <= 10.0 * lim.dq_max * (1 + 1e-9)), sc.name


@pytest.mark.parametrize("throws", ["toss", "gentle"])
def test_contacts_and_bounces_agree_over_an_evaluation(throws):
    from paddlecatch.evaluate import evaluate

    report = evaluate(n=6, seed=0, jobs=2, throws=throws)
    assert len(report["per_throw"]) == 6
    for row in report["per_throw"]:
        assert row["bounces"] <= row["contacts"], row
        if row["outcome"] == "caught":
            assert row["bounces"] <= row["contacts"] - 1, row


def test_the_hold_refuses_to_fold_the_arm_into_itself(system):
    """While the paddle levels and holds (motions no plan checked), a command that would
    bring overlapping parts closer within the look-ahead is replaced by a stop; one that
    moves them apart, or keeps them clear, passes unchanged."""
    from paddlecatch.control.catcher import Catcher
    from paddlecatch.control.phases import Phase
    from paddlecatch.robot.collision_kernels import BodyClearance

    body = BodyClearance(system.collision)
    catcher = Catcher(system.controller, system.physics, system.q_start, system.length_scale,
                      system.standoff, system.planner.workspace_radius, None, body=body)
    catcher.phase = Phase.LEVEL_AND_HOLD
    toward = (FOLDED - system.q_start) / catcher.BODY_LOOKAHEAD  # into link 3 within it
    assert body(system.q_start) > 0.03 and body(FOLDED) < -0.05
    halfway = system.q_start + 0.8 * (FOLDED - system.q_start)
    assert body(halfway) < body(system.q_start)
    assert np.all(catcher._clear_of_itself(system.q_start, toward) == 0.0)
    assert np.array_equal(catcher._clear_of_itself(system.q_start, -toward), -toward)
    small = 0.01 * toward  # stays clear over the look-ahead
    assert np.array_equal(catcher._clear_of_itself(system.q_start, small), small)
    # the same check, compiled, against the numpy reference
    from paddlecatch.robot.collision import arm_clearances, self_clearances

    q = np.stack([system.q_start, halfway, FOLDED, FOREARM_FOLDED])
    ref = np.minimum(self_clearances(system.collision, q).min(axis=1),
                     arm_clearances(system.collision, q).min(axis=1))
    assert np.allclose([body(x) for x in q], np.minimum(ref, body.cap), atol=1e-12)


class _Bow:
    """A controller of one's own: joint 2 forward at 4 rad/s, the paddle then the arm
    into the ground."""

    def tick(self, t, q, arm, p_ball, v_ball):
        return np.array([0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_an_arm_driven_into_the_ground_has_collided_in_both_engines():
    pytest.importorskip("mujoco")
    import paddlecatch
    from paddlecatch.crosscheck import crosscheck_episode

    ep = paddlecatch.simulate("drop-down", controller=_Bow())
    reason = ep.summary()["reason"]
    assert ep.outcome == "collided", reason
    assert reason.startswith("the robot struck the ground: paddle_disc at t = 0.2"), reason
    mujoco = crosscheck_episode(ep.record)
    assert mujoco.outcome == "collided" and mujoco.agrees, mujoco.reason
    assert mujoco.min_robot_height < -0.1  # the meshes went deep into the floor too


def test_the_environment_ends_an_episode_whose_arm_strikes_the_ground():
    pytest.importorskip("gymnasium")
    from paddlecatch.envs import CatchEnv

    env = CatchEnv(action_repeat=1)
    env.reset(options={"scenario": "drop-down"})
    bow = _Bow().tick(0.0, None, None, None, None)
    while True:
        _, reward, terminated, truncated, info = env.step(bow)
        if terminated or truncated:
            break
    assert terminated and info["outcome"] == "collided", info["reason"]
    assert "paddle_disc" in info["reason"] and info["t_s"] == pytest.approx(0.229, abs=0.005)
    assert reward <= -env.config.reward.failure_penalty
