"""The built-in catcher with camera sensing: truth and belief apart, plans in flight."""

import dataclasses

import numpy as np
import pytest

from paddlecatch.ball.kernels import predict_flight_fast
from paddlecatch.ball.scenarios import get_scenario
from paddlecatch.configure import build_system
from paddlecatch.episode import Episode, run_episode
from paddlecatch.exceptions import ConfigError
from paddlecatch.outcome import first_contact_index, summarize
from paddlecatch.planning.realtime import plan_realtime
from paddlecatch.sensed_catch import planning_system
from paddlecatch.sensing.camera import CameraConfig
from paddlecatch.sensing.camera_sensor import CameraSensor
from paddlecatch.sensing.config import ReplanConfig, SensingConfig
from paddlecatch.sensing.estimator import EstimatorConfig


@pytest.fixture(scope="module")
def drag_system():
    return build_system("ideal", overrides={"physics": {"drag": True}})


def _same(a, b):
    for name in Episode.ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name


def test_perfect_sensing_is_todays_episode_bit_for_bit(system):
    scenario = get_scenario("side")
    today = run_episode(system, scenario)
    _same(today, run_episode(system, scenario, sensing=SensingConfig("perfect")))
    assert today.sensing is None


@pytest.fixture(scope="module")
def camera_episode(drag_system):
    return run_episode(drag_system, get_scenario("drop-down"),
                       sensing=SensingConfig("camera", camera=CameraConfig(seed=4)))


def test_camera_episode_is_deterministic_with_its_seed(drag_system, camera_episode):
    again = run_episode(drag_system, get_scenario("drop-down"),
                        sensing=SensingConfig("camera", camera=CameraConfig(seed=4)))
    _same(camera_episode, again)
    assert np.array_equal(camera_episode.sensing.frame_p, again.sensing.frame_p)
    other = run_episode(drag_system, get_scenario("drop-down"), max_duration=0.3,
                        sensing=SensingConfig("camera", camera=CameraConfig(seed=5)))
    assert not np.array_equal(camera_episode.sensing.frame_p[:10], other.sensing.frame_p[:10])


def test_the_catcher_sees_only_the_estimate(camera_episode):
    r = camera_episode.sensing
    # a frame every 10 ms from t = 0, each 20 ms late; the first plan once the filter is ready
    assert np.allclose(np.diff(r.frame_t_capture), 0.01, atol=1e-9)
    assert np.allclose(r.frame_t - r.frame_t_capture, 0.02, atol=1e-9)
    assert r.plan_t[0] > r.frame_t[2] and r.plan_why[0] == "first"
    assert not np.any(camera_episode.phase[camera_episode.t < r.plan_t[0]] != 0)
    # the estimate is of the truth: millimetres, centimetres per second once started
    # (in free flight: until the paddle first touches the ball, within the closing window)
    seen = ~np.isnan(r.estimate[:, 0])
    touch = camera_episode.t[first_contact_index(camera_episode)]
    late = seen & (r.frame_t > 0.15) & (r.frame_t < touch - 0.01)
    assert np.max(np.linalg.norm(r.estimate[late, :3] - r.true_p[late], axis=1)) < 0.01
    assert np.max(np.linalg.norm(r.estimate[late, 3:6] - r.true_v[late], axis=1)) < 0.15
    assert r.covariance.shape == (len(r.frame_t), 6, 6)


def test_the_planner_predicts_with_the_estimators_drag(drag_system):
    off = planning_system(drag_system, False, 0.507)
    assert off.physics.drag is False and drag_system.physics.drag is True
    assert planning_system(drag_system, True, 0.507) is drag_system
    other = planning_system(drag_system, True, 0.6)
    assert other.physics.drag_coefficient == 0.6
    assert planning_system(drag_system, True, 0.6) is other


def _replan_jumps(drag_system, blend_s):
    """(command change at each replan of the moving arm, the motion's own largest change
    over the 10 ms before it) [rad/s per tick], for a camera drop-down with ``blend_s``."""
    ep = run_episode(drag_system, get_scenario("drop-down"), max_duration=0.45,
                     sensing=SensingConfig("camera", camera=CameraConfig(seed=1),
                                           replan=ReplanConfig(blend_s=blend_s)))
    r = ep.sensing
    k_start = int(np.argmax(ep.phase == 1))
    moving = [t for t, a in zip(r.plan_t, r.plan_adopted) if a and t > ep.t[k_start]]
    assert moving, "no plan while the arm moved"
    step = np.abs(np.diff(ep.dq, axis=0)).max(axis=1)  # command change per tick [rad/s]
    ks = [int(round(t / 1e-3)) for t in moving]  # ep.dq[k + 1]: the new plan's first command
    return np.array([step[k:k + 3].max() for k in ks]), np.array([step[k - 10:k].max() for k in ks])


def test_retargeting_keeps_the_commanded_motion_continuous(drag_system):
    """With the default 30 ms blend no replan changes the command by more than 3x the
    motion's own changes just before (measured: at most 2.6x, when a replan moves the
    intercept 5 ms while the ideal arm accelerates at ~200 rad/s^2); retargeting without
    the blend jumps by up to 17x in the same episode, which the bound catches."""
    jump, before = _replan_jumps(drag_system, ReplanConfig().blend_s)
    assert np.all(jump <= 3.0 * before + 0.05), (jump, before)
    jump, before = _replan_jumps(drag_system, 0.001)
    assert np.any(jump > 3.0 * before + 0.05)


@pytest.mark.parametrize("make", [
    lambda: ReplanConfig(tol_position_m=-1.0), lambda: ReplanConfig(min_lead_s=0.0),
    lambda: SensingConfig("radar"), lambda: EstimatorConfig(q_accel=-1.0),
])
def test_bad_sensing_settings_are_config_errors(make):
    with pytest.raises(ConfigError):
        make()


def test_a_camera_episode_records_its_plans(camera_episode):
    r = camera_episode.sensing
    assert len(r.plan_t) == len(r.plan_ms) == len(r.plan_why) >= 1
    adopted = r.plan_adopted
    assert np.all(np.isfinite(r.plan_intercept_t[adopted]))
    assert dataclasses.asdict(CameraConfig(seed=4)) == r.camera


def test_simulate_takes_the_camera():
    from paddlecatch import simulate

    ep = simulate("drop-down", sensing="camera", duration_s=0.2)
    assert ep.record.sensing is not None and len(ep.record.sensing.frame_t) >= 15


# -- the closing window (control/window.py) and the camera's catches --------------------

@pytest.fixture(scope="module")
def still_air():
    return build_system("ideal", overrides={"physics": {"drag": False}})


def _camera(**replan):
    return SensingConfig("camera", camera=CameraConfig(seed=0),
                         estimator=EstimatorConfig(drag=False), replan=ReplanConfig(**replan))


def test_a_camera_catches_the_side_demo_with_its_seed(still_air):
    ep = run_episode(still_air, get_scenario("side"), sensing=_camera())
    s = summarize(ep)
    assert s["outcome"] == "caught" and s["bounces"] == 0, s["reason"]
    assert s["contact_velocity_mismatch"]["total"] <= still_air.physics.stickiness
    assert s["contact_offset"] <= 0.01
    again = summarize(run_episode(still_air, get_scenario("side"), sensing=_camera()))
    assert again["contact_velocity_mismatch"] == s["contact_velocity_mismatch"]
    assert again["first_contact_t"] == s["first_contact_t"]


def _biased_contact(system, monkeypatch, bias_m: float, **replan):
    """The first contact of drop-down (face normal +z) seen by a noiseless camera whose
    estimate is ``bias_m`` off along z: (relative normal speed [m/s], time [s], window)."""
    observe = CameraSensor.observe

    def biased(self, t, p, v):
        seen = observe(self, t, p, v)
        return seen._replace(p_world=seen.p_world + np.array([0.0, 0.0, bias_m]))

    monkeypatch.setattr(CameraSensor, "observe", biased)
    sensing = SensingConfig("camera", camera=CameraConfig(noise_m=0.0),
                            estimator=EstimatorConfig(drag=False), replan=ReplanConfig(**replan))
    ep = run_episode(system, get_scenario("drop-down"), max_duration=0.6, sensing=sensing)
    k = first_contact_index(ep)
    return abs(float(ep.contact_velocity[k] @ ep.tip_rot[k, :, 2])), float(ep.t[k]), ep


@pytest.mark.parametrize("bias_m", [0.005, -0.005])
def test_the_closing_window_turns_a_normal_error_into_a_soft_contact(still_air, monkeypatch,
                                                                     bias_m):
    cfg = ReplanConfig()
    speed, t, ep = _biased_contact(still_air, monkeypatch, bias_m)
    t_c = ep.plan.plan.t_c
    assert t_c - cfg.window_s <= t <= t_c + 0.25 * cfg.window_s  # within the window
    assert speed < still_air.physics.stickiness  # the ball sticks
    assert speed == pytest.approx(cfg.closing_speed_mps, abs=0.02)
    # a belief 5 mm high makes the paddle early: without the window it meets the ball
    # tangentially, at the relative speed stage 2's jerk has built up by then
    if bias_m > 0:
        tangent, _, _ = _biased_contact(still_air, monkeypatch, bias_m, window_s=0.0)
        assert tangent > still_air.physics.stickiness


def test_stage_one_ends_where_the_window_starts():
    from paddlecatch.control.window import NORMAL_RAMP_S, open_window, window_start

    system = build_system("ideal")
    ball = get_scenario("side").initial_state()  # its normal turns as the ball falls
    plan = plan_realtime(system, ball, 0.0).plan
    path = predict_flight_fast(ball, 1.0, system.physics)
    t0, width = window_start(plan.spline, plan.t_c, 0.14, 0.0)
    assert width == pytest.approx(0.14) and t0 == pytest.approx(plan.t_start - 0.14)
    k_open = round((plan.t_c - width) / system.physics.dt)
    spline, window = open_window(plan.spline, plan.t_c, t0, path[k_open], system.standoff,
                                 0.075, width, plan.slowdown)
    end = spline.at(window.t_open)
    ref = tuple(np.empty(3) for _ in range(4))
    window.reference_into(window.t_open, 0.0, None, system.standoff, *ref)
    assert np.allclose(end.p_d[0], ref[0], atol=1e-9) and np.allclose(end.v_d[0], ref[1],
                                                                       atol=1e-9)
    assert np.allclose(end.n_d[0], ref[2], atol=1e-9) and np.allclose(ref[3], 0.0, atol=1e-12)
    # the believed gap closes at the closing speed, zero mid-window
    assert window.gap(window.t_zero) == 0.0
    assert window.gap(window.t_open) == pytest.approx(0.075 * 0.07)
    # the normal turns from rest, and its rate is its derivative (finite differences)
    assert np.allclose(window.normal_at(window.t_open)[1], 0.0, atol=1e-12)
    for t in (window.t_open + 0.5 * NORMAL_RAMP_S, window.t_zero):
        h = 1e-6
        fd = (window.normal_at(t + h)[0] - window.normal_at(t - h)[0]) / (2 * h)
        assert np.allclose(window.normal_at(t)[1], fd, atol=1e-5)
        assert np.linalg.norm(fd) > 0.1  # [1/s]: it does turn


def test_the_on_face_tracker_finds_a_drift():
    from paddlecatch.sensing.on_face import OnFaceTracker

    tracker, n = OnFaceTracker(), np.array([0.0, 0.0, 1.0])
    drift = np.array([0.02, -0.01, 0.0])  # m/s across the face
    for i in range(200):
        t = 0.01 * i
        tracker.update(t, np.array([0.003, 0.0, 0.004]) + drift * t, n)  # z: dropped
    c, c_dot = tracker.at(2.0, n)
    assert np.allclose(c_dot, drift, atol=1e-6)
    assert np.allclose(c, np.array([0.003, 0.0, 0.0]) + drift * 2.0, atol=1e-6)


def test_panda_follows_a_gentle_lob_through_its_bounces_with_the_camera():
    """``panda`` meets a gentle lob at a fraction of its speed: the ball bounces on the face
    and the estimate goes through every contact the paddle feels (a new flight each, then
    at rest on the face) - caught over its bounces, as with perfect sensing."""
    from paddlecatch.ball.scenarios import from_start
    from paddlecatch.sensing.config import sensing_config
    from paddlecatch.throw_family import draw_throw

    system = build_system("panda", overrides={"physics": {"drag": True}})
    scenario = from_start(draw_throw("gentle", 0, ()), None)
    ep = run_episode(system, scenario, sensing=sensing_config("camera", seed=0, world_drag=True))
    s = summarize(ep)
    assert s["outcome"] == "caught", s["reason"]
    assert s["bounces"] >= 3 and ep.plan.plan.match < 1.0
    r = ep.sensing
    # the first plan on the first estimate (three frames and the latency: 40 ms)
    assert r.plan_t[0] == pytest.approx(0.04, abs=1e-9) and r.plan_adopted[0]
    # after the first contact every frame passes the gate and the estimate stays on the
    # ball (millimetres) through the bounces and at rest on the face
    k = first_contact_index(ep)
    after = r.frame_t > ep.t[k]
    assert after.sum() > 100 and r.frame_accepted[after].all()
    err = np.linalg.norm(r.estimate[after, 0:3] - r.true_p[after], axis=1)
    assert np.max(err) < 0.01 and np.median(err) < 0.003
