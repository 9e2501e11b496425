"""The real-time planner chooses the exhaustive search's intercept (not timed)."""

import dataclasses

import numpy as np
import pytest

from paddlecatch.ball.kernels import predict_flight_fast
from paddlecatch.ball.scenarios import NAMED_SCENARIOS, get_scenario
from paddlecatch.episode import with_start_pose
from paddlecatch.planning.candidates import make_candidates, references
from paddlecatch.planning.fast_rollout import fast_rollout
from paddlecatch.planning.intercept import plan_intercept
from paddlecatch.planning.realtime import MATCH_LEVELS, exhaustive_partial_match, plan_realtime
from paddlecatch.planning.screen import Prescreen, prescreen, screen_system


def agrees(exhaustive, fast) -> bool:
    """Same full-match choice (a partial match counts as none): both none, the same
    candidate time within 2 ms, or a condition number within 2 %."""
    full = fast.plan if fast.plan is None or fast.plan.match == 1.0 else None
    if exhaustive.plan is None or full is None:
        return exhaustive.plan is None and full is None
    return (abs(exhaustive.plan.t_c - full.t_c) <= 0.002 + 1e-9
            or full.condition_number <= 1.02 * exhaustive.plan.condition_number)


@pytest.mark.parametrize("robot, throws", [("ideal", "human"), ("panda", "human"),
                                           ("panda", "gentle")])
def test_agrees_with_exhaustive_search_on_named_and_200_random_throws(
        system, panda_system, robot, throws):
    base = system if robot == "ideal" else panda_system
    scenarios = [*NAMED_SCENARIOS.values(), *(get_scenario("random", s, throws) for s in range(200))]
    results = []
    for sc in scenarios:
        sy, ball = with_start_pose(base, sc), sc.initial_state()
        results.append(agrees(plan_intercept(sy, ball, rollout_fn=fast_rollout),
                              plan_realtime(sy, ball)))
    assert all(results[:len(NAMED_SCENARIOS)])  # every named scenario
    assert np.mean(results) >= 0.95


def test_plan_found_where_the_search_was_coarse_is_polished(system):
    """Underhand tosses whose candidates of the lowest screened condition number all
    fail after the intercept (the paddle would fold into the arm): the plan then lies
    where only every 12th candidate was screened, and without refining around it the
    exhaustive search's choice a few ms away was missed (these six disagreed; a seventh,
    60, now has the exhaustive choice on a 2 ms island between candidates that fold the
    forearm onto the base, which no coarse-to-fine search is sure to find). On 146 the
    search itself now lands next to the choice, and only the polish reaches it (without
    the polish it disagrees)."""
    for seed in (22, 25, 26, 32, 51, 91, 146):
        sc = get_scenario("random", seed, "toss")
        sy, ball = with_start_pose(system, sc), sc.initial_state()
        fast = plan_realtime(sy, ball)
        assert fast.plan is not None
        assert agrees(plan_intercept(sy, ball, rollout_fn=fast_rollout), fast), seed


def test_best_partial_match_agrees_with_the_exhaustive_partial_search(panda_system):
    """Same match level, and the same candidate (2 ms) or a relative speed within 2 %."""
    hits = []
    for sc in [NAMED_SCENARIOS[n] for n in ("gentle-toss", "short-drop", "hand-off")] + [
            get_scenario("random", s, "gentle") for s in range(40)]:
        sy, ball = with_start_pose(panda_system, sc), sc.initial_state()
        ex = exhaustive_partial_match(sy, ball)
        rt = plan_realtime(sy, ball).plan
        if ex is None or rt is None or rt.match == 1.0:
            hits.append(ex is None and (rt is None or rt.match == 1.0))
            continue
        same_level = rt.match == ex.match
        hits.append(same_level and (abs(rt.t_c - ex.t_c) <= 0.002 + 1e-9
                                    or rt.mismatch <= 1.02 * ex.mismatch))
    assert np.mean(hits) >= 0.95, hits


def test_prescreen_never_prunes_a_candidate_the_limits_allow(panda_system):
    """Pruning keeps every candidate whose unrolled stage 1 is within the limits."""
    from paddlecatch.ball.kernels import predict_flight_fast
    from paddlecatch.planning.candidates import make_candidates, references
    from paddlecatch.planning.intercept import within_limits
    for name in ("gentle-toss", "short-drop", "hand-off"):
        sc = NAMED_SCENARIOS[name]
        sy = with_start_pose(panda_system, sc)
        path = predict_flight_fast(sc.initial_state(), sy.planner.horizon, sy.physics)
        tip = sy.robot.tip_pose(sy.q_start)
        cands = make_candidates(sy, path, 0.0, 0.0, n0=tip.n_world).candidates
        for match in (1.0, 0.4, 0.0):
            spline, ball_ref = references(sy, cands, 0.0, tip.p_world_tip, tip.n_world, match=match)
            kept = prescreen(sy, sy.q_start, spline)
            result = fast_rollout(sy, sy.q_start, 0.0, cands.face, spline, ball_ref,
                                  stage1_only=True)
            fits = within_limits(sy, result)
            assert np.all(kept[fits]), (name, match)


def test_unreachable_is_not_a_shortcut(system):
    ball = get_scenario("random", 2).initial_state()  # rejected by the exhaustive search
    ex = plan_intercept(system, ball, rollout_fn=fast_rollout)
    rt = plan_realtime(system, ball)
    assert (ex.plan is None) == (rt.plan is None)
    if rt.plan is None:
        assert rt.counts["stage1_rollouts"] == rt.counts["candidates"]  # it tried them all


def _candidates(sy, sc):
    from paddlecatch.ball.kernels import predict_flight_fast
    from paddlecatch.planning.candidates import make_candidates
    path = predict_flight_fast(sc.initial_state(), sy.planner.horizon, sy.physics)
    tip = sy.robot.tip_pose(sy.q_start)
    return make_candidates(sy, path, 0.0, 0.0, n0=tip.n_world).candidates, tip


def test_screen_gives_the_1ms_rollouts_peaks_and_condition_numbers(panda_system):
    """Where the limits decide (peaks within 0.5-1.5x the margin), the 5 ms screen's
    peak joint speed and acceleration are within 5 % of the 1 ms rollout's, and it
    puts nothing the margin allows past its slack (so it rejects no candidate the
    limits allow); its condition numbers are within 2 %. Limits are not enforced
    here, so that no rollout stops early."""
    import dataclasses

    from paddlecatch.planning.candidates import references
    from paddlecatch.planning.intercept import limit_ratios
    from paddlecatch.planning.screen import SCREEN_LIMIT_SLACK
    from paddlecatch.robot.kinematics import condition_numbers
    from paddlecatch.robot.profiles import get_profile
    margin = panda_system.planner.limit_margin
    near = 0
    for name, match in (("gentle-toss", 0.5), ("hand-off", 0.4), ("short-drop", 0.4),
                        ("side", 0.2)):
        sc = NAMED_SCENARIOS[name]
        sy = dataclasses.replace(with_start_pose(panda_system, sc), profile=get_profile("ideal"))
        cands, tip = _candidates(sy, sc)
        spline, ball_ref = references(sy, cands, 0.0, tip.p_world_tip, tip.n_world, match=match)
        fine = fast_rollout(sy, sy.q_start, 0.0, cands.face, spline, ball_ref, stage1_only=True)
        coarse = fast_rollout(screen_system(sy), sy.q_start, 0.0, cands.face, spline, ball_ref,
                              stage1_only=True)
        r_fine = limit_ratios(sy, fine)[:, :2]
        r_coarse = limit_ratios(sy, coarse)[:, :2]
        fits = np.max(r_fine, axis=1) <= margin
        assert np.all(np.max(r_coarse[fits], axis=1) <= SCREEN_LIMIT_SLACK * margin), name
        decides = (r_fine >= 0.5 * margin) & (r_fine <= 1.5 * margin)
        near += int(decides.sum())
        assert np.all(np.abs(r_coarse[decides] / r_fine[decides] - 1.0) <= 0.05), name
        k_fine = condition_numbers(fine.J_task_contact, sy.length_scale)
        k_coarse = condition_numbers(coarse.J_task_contact, sy.length_scale)
        assert np.all(np.abs(k_coarse / k_fine - 1.0) <= 0.02), name
    assert near > 100  # the comparison covered the region that matters


def _direct_references(sy, cands, p0, n0, match, v0=None, a0=None):
    """The stage-1 spline and ball reference at ``match`` built directly (a septic
    per candidate from its scaled end state, the normal blended toward the start)."""
    from paddlecatch.control.references import BallStopReference, InterceptSpline, normalize
    from paddlecatch.control.splines import stop_initial_jerk
    from paddlecatch.planning.candidates import start_times
    B = len(cands)
    t0 = np.zeros(B) if v0 is not None else start_times(sy, cands, 0.0, p0)
    n_start = cands.face[:, None] * n0
    n_c, p_tip = cands.n_c, cands.p_tip
    if match < 1.0:
        n_c = normalize(match * cands.n_c + (1.0 - match) * n_start)
        p_tip = cands.p_ball - sy.standoff * n_c
    v_c, a_c = match * cands.v_ball, match * cands.a_ball
    spline = InterceptSpline.build(
        t0, cands.t_c, np.broadcast_to(p0, (B, 3)), p_tip, v_c, a_c,
        match * stop_initial_jerk(cands.v_ball, cands.a_ball, cands.slowdown), n_start, n_c,
        v0=None if v0 is None else np.broadcast_to(v0, (B, 3)),
        a0=None if a0 is None else np.broadcast_to(a0, (B, 3)))
    return spline, BallStopReference(cands.t_c, cands.slowdown, cands.p_ball, v_c, a_c, n_c)


def test_reference_family_equals_direct_references_at_every_match(panda_system):
    """The family's linear decomposition (start + match x motion + end point) gives
    the splines a direct build gives, and the prescreen computed on the family
    keeps what the prescreen of each direct spline keeps."""
    from paddlecatch.planning.candidates import ReferenceFamily
    sc = NAMED_SCENARIOS["hand-off"]
    sy = with_start_pose(panda_system, sc)
    cands, tip = _candidates(sy, sc)
    for moving in (None, (np.array([0.3, -0.1, 0.2]), np.array([1.0, 2.0, -3.0]))):
        v0, a0 = (None, None) if moving is None else moving
        family = ReferenceFamily(sy, cands, 0.0, tip.p_world_tip, tip.n_world, v0_tip=v0, a0_tip=a0)
        pre = Prescreen(sy, sy.q_start)
        estimate = pre.family(family)
        for match in (1.0, *MATCH_LEVELS):
            want = _direct_references(sy, cands, tip.p_world_tip, tip.n_world, match, v0, a0)
            got = family.at(match)
            for a, b in zip(want[0] + want[1], got[0] + got[1]):
                np.testing.assert_allclose(b, a, rtol=0, atol=1e-10)
            direct = np.max(pre.ratios(want[0]), axis=0)  # the direct spline's estimate
            np.testing.assert_allclose(estimate.ratio(match), direct, rtol=1e-9)
            sample = np.arange(0, len(cands), 5)
            np.testing.assert_allclose(estimate.subset(sample).ratio(match), direct[sample],
                                       rtol=1e-9)
            clear = np.abs(direct / pre.bound - 1.0) > 1e-9  # (not at the bound to rounding)
            assert np.array_equal((estimate.ratio(match) <= pre.bound)[clear],
                                  pre.keep(want[0])[clear])


def test_contact_lag_estimate_matches_the_rollouts_and_prunes_no_catch(system):
    """The stopping reference alone gives the contact-lag slip of a candidate's stage 2
    within 10 % of the rollout's (tracking candidates), so its prescreen (at
    LAG_SCREEN_SLACK past the bound) never prunes a candidate the rollout accepts."""
    from paddlecatch.planning.candidates import references
    from paddlecatch.planning.intercept import passes
    from paddlecatch.planning.screen import LAG_SCREEN_SLACK, lag_estimate

    for sc in [get_scenario("random", s, "human") for s in range(4)] + [
            get_scenario("random", s, "toss") for s in range(4)]:
        sy = with_start_pose(system, sc)
        cands, tip = _candidates(sy, sc)
        spline, ball_ref = references(sy, cands, 0.0, tip.p_world_tip, tip.n_world)
        result = fast_rollout(sy, sy.q_start, 0.0, cands.face, spline, ball_ref)
        estimate = lag_estimate(sy, ball_ref)
        tracking = result.max_position_error <= sy.planner.max_track_error
        rollout = sy.planner.contact_lag * result.turning_deceleration
        ratio = estimate[tracking] / np.maximum(rollout[tracking], 1e-12)
        assert np.all((ratio > 0.9) & (ratio < 1.1)), sc
        pruned = estimate > LAG_SCREEN_SLACK * sy.planner.max_compliance_slip
        assert not np.any(pruned & passes(sy, result)), sc


def test_infeasible_words_come_after_the_decision_and_name_the_limit(panda_system):
    """Underhand tosses the panda cannot catch: the decision (no plan) leaves the
    words to be worked out when the reason is first read - once - and they name the
    binding limit (infeasible), as the eager words did."""
    found = 0
    for seed in range(10):
        sc = get_scenario("random", seed, "toss")
        sy, ball = with_start_pose(panda_system, sc), sc.initial_state()
        fast = plan_realtime(sy, ball)
        if fast.plan is not None:
            continue
        assert fast.explain is not None
        words = fast.reason
        assert fast.reason is words  # worked out once
        if fast.infeasible:
            found += 1
            assert words.startswith("infeasible within Franka's limits")
            assert "velocity limit" in words and "m/s" in words
    assert found >= 1


def _assert_set_aside_fail(sy, ball, fast, search, mask, at_least):
    """At least ``at_least`` candidates of ``search`` are set aside (``mask``), every one
    of them fails the exact whole rollout, and the plan is the exhaustive search's."""
    from paddlecatch.planning.intercept import passes

    aside = np.flatnonzero(mask)
    assert len(aside) >= at_least
    exact = fast_rollout(sy, sy.q_start, 0.0, search.cands.face, search.spline, search.ball_ref,
                         rows=aside, ball_path=fast.path, path_t0=0.0, path_dt=sy.physics.dt)
    assert not passes(sy, exact).any()
    assert agrees(plan_intercept(sy, ball, rollout_fn=fast_rollout), fast)


def test_feasibility_map_sets_aside_only_intercepts_that_fail(system):
    """The report's drop: the best-conditioned intercepts fold the forearm onto the base
    in stage 2, so the planner maps where whole motions pass from the coarse level and
    sets aside the candidates between coarse ones that fail. Every candidate it set
    aside fails the exact whole rollout, and the plan is the exhaustive search's."""
    import paddlecatch.planning.realtime as rt

    sc = NAMED_SCENARIOS["drop-down"]
    sy, ball = with_start_pose(system, sc), sc.initial_state()
    searches = []
    original = rt._Search.map_feasibility

    def spy(self, *args):
        searches.append(self)
        return original(self, *args)

    rt._Search.map_feasibility = spy
    try:
        fast = plan_realtime(sy, ball)
    finally:
        rt._Search.map_feasibility = original
    assert len(searches) == 1  # the map was made
    search = searches[0]
    _assert_set_aside_fail(sy, ball, fast, search, search.presumed_out, at_least=10)


@pytest.mark.parametrize("seed", [63, 65])
def test_calibrated_screen_sets_aside_only_intercepts_that_fail(system, seed, monkeypatch):
    """Underhand tosses whose best-conditioned stretch turns the face a few per cent too
    fast in stage 2: the 5 ms screen passes it, the exact rollout does not. Once one
    exact rollout has failed, its ratio to the screen sets its neighbours aside: every
    candidate so set aside fails the exact whole rollout, the plan is the exhaustive
    search's, and it takes fewer exact rollouts than without the correction."""
    import paddlecatch.planning.realtime as rt
    import paddlecatch.planning.screen as screen_module

    # the screen's turning as it reads it (its own correction factor, tested below, turns
    # most of these away before an exact rollout): the calibration alone
    monkeypatch.setattr(screen_module, "SCREEN_TURNING_FACTOR", 1.0)
    sc = get_scenario("random", seed, "toss")
    # a new system object: its screens are derived anew (they are cached per system)
    sy, ball = dataclasses.replace(with_start_pose(system, sc)), sc.initial_state()
    searches = []
    original = rt._Search.calibrate

    def spy(self):
        searches.append(self)
        return original(self)

    monkeypatch.setattr(rt._Search, "calibrate", spy)
    fast = plan_realtime(sy, ball)
    search = searches[-1]
    _assert_set_aside_fail(sy, ball, fast, search, search.deferred, at_least=5)
    monkeypatch.setattr(rt, "CALIBRATE_WINDOW", 0)
    plain = plan_realtime(sy, ball)
    assert plain.plan.t_c == fast.plan.t_c
    assert fast.counts["whole_rollouts"] < plain.counts["whole_rollouts"]


def test_screen_turning_factor_rejects_only_intercepts_that_fail(system):
    """The screen reads stage 2's turning low, so it checks that turning times
    SCREEN_TURNING_FACTOR: over 20 tosses, every candidate that only the factor rejects
    (its screened turning within the factor under the bound) fails the exact rollout's
    contact-lag check, and there are such candidates."""
    from paddlecatch.planning.screen import SCREEN_TURNING_FACTOR

    cfg = system.planner
    band = 0
    for seed in range(20):
        sc = get_scenario("random", seed, "toss")
        sy, ball = with_start_pose(system, sc), sc.initial_state()
        path = predict_flight_fast(ball, cfg.horizon, sy.physics)
        tip0 = sy.robot.tip_pose(sy.q_start)
        cands = make_candidates(sy, path, 0.0, 0.0, n0=tip0.n_world).candidates
        if not len(cands):
            continue
        spline, ball_ref = references(sy, cands, 0.0, tip0.p_world_tip, tip0.n_world)
        kwargs = {"ball_path": path, "path_t0": 0.0, "path_dt": sy.physics.dt}
        screened = fast_rollout(screen_system(sy), sy.q_start, 0.0, cands.face, spline,
                                ball_ref, **kwargs)
        slip = cfg.contact_lag * screened.turning_deceleration
        rows = np.flatnonzero((slip > cfg.max_compliance_slip / SCREEN_TURNING_FACTOR)
                              & (slip <= cfg.max_compliance_slip))
        if len(rows):
            exact = fast_rollout(sy, sy.q_start, 0.0, cands.face, spline, ball_ref, rows=rows,
                                 **kwargs)
            assert np.all(cfg.contact_lag * exact.turning_deceleration
                          > cfg.max_compliance_slip), seed
        band += len(rows)
    assert band >= 5


@pytest.mark.parametrize("seed", [54, 65])
def test_whole_screen_from_stage2_alone_is_the_joined_screen(system, seed):
    """The whole-motion screen decides from the resumed stage 2 alone: on every candidate
    a toss's search screened in stage 1, the same pass / fail, failure counts and
    calibration records as joining both stages and checking the joined records."""
    import paddlecatch.planning.realtime as rt
    from paddlecatch.planning.fast_rollout import join_stages
    from paddlecatch.planning.intercept import passes

    sc = get_scenario("random", seed, "toss")
    sy, ball = with_start_pose(system, sc), sc.initial_state()
    searches = []
    original = rt._Search.lazy_stage2

    def spy(self, *args, **kwargs):
        searches.append(self)
        return original(self, *args, **kwargs)

    rt._Search.lazy_stage2 = spy
    try:
        plan_realtime(sy, ball)
    finally:
        rt._Search.lazy_stage2 = original
    search = searches[0]
    rows = np.flatnonzero(search._has_stage1 & np.isfinite(search.kappa))
    assert len(rows) >= 20
    screen = search.problem.screen_whole
    stage2 = fast_rollout(screen, search.q0, search.t0, search.cands.face, search.spline,
                          search.ball_ref, rows=rows, stop_at_collision=True,
                          resume=search._state.take(rows), **search.problem.path)
    # the stage-1 screen of these rows again: the state the search kept is its end state
    stage1, state = fast_rollout(search.screen, search.q0, search.t0, search.cands.face,
                                 search.spline, search.ball_ref, stage1_only=True, rows=rows,
                                 stop_at_collision=True, with_state=True, **search.problem.path)
    for kept, fresh in zip(search._state.take(rows), state):
        assert np.array_equal(kept, fresh)
    joined = join_stages(stage1, stage2)
    expected_failures, failures = {}, {}
    expected = passes(screen, joined, failures=expected_failures)
    search.problem.failures = failures
    ok, records = search._whole_from_stage2(screen, rows, stage2)
    assert np.array_equal(ok, expected) and 0 < ok.sum() < len(rows)
    assert failures == expected_failures
    assert np.array_equal(records, rt._records(joined))
