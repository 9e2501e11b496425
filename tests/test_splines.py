"""Reference profiles: boundary conditions and derivatives by finite differences."""

import numpy as np

from paddlecatch.control.references import InterceptSpline, contact_normal, slew_limit
from paddlecatch.control.splines import (
    polynomial_eval,
    quintic_coefficients,
    quintic_eval,
    septic_coefficients,
    stop_distance,
    stop_initial_jerk,
    stop_profile,
)

RNG = np.random.default_rng(3)
B = 5


def vecs(n):
    return [RNG.normal(size=(B, 3)) for _ in range(n)]


def test_septic_meets_all_boundary_derivatives():
    p0, v0, a0, j0, p1, v1, a1, j1 = vecs(8)
    T = RNG.uniform(0.2, 1.0, B)
    c = septic_coefficients(p0, v0, a0, j0, p1, v1, a1, j1, T)
    for s, (p, v, a, j) in ((0.0, (p0, v0, a0, j0)), (1.0, (p1, v1, a1, j1))):
        P, V, A = polynomial_eval(c, np.full(B, s), T)
        assert np.allclose(P, p, atol=1e-12) and np.allclose(V, v, atol=1e-10)
        assert np.allclose(A, a, atol=1e-9)
        # jerk from the coefficients: sum_k k (k-1) (k-2) c_k s^(k-3) / T^3
        jerk = sum(k * (k - 1) * (k - 2) * c[:, k] * s ** (k - 3) for k in range(3, 8))
        assert np.allclose(jerk / T[:, None] ** 3, j, atol=1e-9)


def test_polynomial_derivatives_are_consistent():
    c = septic_coefficients(*vecs(8), np.full(B, 0.5))
    T = np.full(B, 0.5)
    s, h = np.full(B, 0.37), 1e-6
    P1, V1, A1 = polynomial_eval(c, s, T)
    P2, V2, _ = polynomial_eval(c, s + h, T)
    assert np.allclose((P2 - P1) / (h * 0.5), V1, atol=1e-4)
    assert np.allclose((V2 - V1) / (h * 0.5), A1, atol=1e-3)


def test_quintic_matches_general_evaluator():
    p0, v0, a0, p1, v1, a1 = vecs(6)
    T = RNG.uniform(0.2, 1.0, B)
    c = quintic_coefficients(p0, v0, a0, p1, v1, a1, T)
    for s in (0.0, 0.3, 1.0):
        for x, y in zip(quintic_eval(c, np.full(B, s), T), polynomial_eval(c, np.full(B, s), T)):
            assert np.allclose(x, y, atol=1e-12)


def test_stop_profile_starts_matched_and_ends_at_rest():
    v0, a0 = vecs(2)
    T = RNG.uniform(0.2, 0.8, B)
    d, v, a = stop_profile(v0, a0, np.zeros(B), T)
    assert np.allclose(d, 0) and np.allclose(v, v0) and np.allclose(a, a0)
    d, v, a = stop_profile(v0, a0, T, T)
    assert np.allclose(v, 0, atol=1e-12) and np.allclose(a, 0, atol=1e-12)
    assert np.allclose(d, stop_distance(v0, a0, T), atol=1e-12)
    d2, v2, a2 = stop_profile(v0, a0, 2 * T, T)  # stays at rest afterwards
    assert np.allclose(d2, d) and np.allclose(v2, 0) and np.allclose(a2, 0)


def test_stop_profile_derivatives_and_initial_jerk():
    v0, a0 = vecs(2)
    T = np.full(B, 0.4)
    h = 1e-6
    for tau in (0.05, 0.2, 0.39):
        d1, v1, a1 = stop_profile(v0, a0, np.full(B, tau), T)
        d2, v2, a2 = stop_profile(v0, a0, np.full(B, tau + h), T)
        assert np.allclose((d2 - d1) / h, v1, atol=1e-4)
        assert np.allclose((v2 - v1) / h, a1, atol=1e-3)
    _, _, a_h = stop_profile(v0, a0, np.full(B, h), T)
    assert np.allclose((a_h - a0) / h, stop_initial_jerk(v0, a0, T), rtol=1e-3, atol=1e-2)
    # jerk vanishes at the end: acceleration is flat there
    _, _, a_e1 = stop_profile(v0, a0, T - 2 * h, T)
    _, _, a_e2 = stop_profile(v0, a0, T - h, T)
    assert np.allclose((a_e2 - a_e1) / h, 0.0, atol=1e-2)  # a nonzero end jerk would be ~|v0|/T^2


def test_contact_normal_opposes_falling_ball_and_is_unit():
    g = np.array([[0.0, 0.0, -9.81]])
    n = contact_normal(np.array([[0.0, 0.0, -3.0]]), g, np.array([0.3]))
    assert np.allclose(n, [[0.0, 0.0, 1.0]])
    v = np.array([[0.0, -2.0, -3.0]])
    n = contact_normal(v, g, np.array([0.3]))
    assert np.isclose(np.linalg.norm(n), 1.0) and (n @ v.T)[0, 0] < 0


def test_intercept_spline_ends_on_the_ball_state():
    p0, p_c, v_c, a_c, j_c = vecs(5)
    n0 = np.tile([0.0, -1.0, 0.0], (B, 1))
    n_c = np.tile([0.0, 0.0, 1.0], (B, 1))
    sp = InterceptSpline.build(np.zeros(B), np.full(B, 0.5), p0, p_c, v_c, a_c, j_c, n0, n_c)
    start, end = sp.at(0.0), sp.at(0.5)
    assert np.allclose(start.p_d, p0) and np.allclose(start.v_d, 0) and np.allclose(start.n_d, n0)
    assert np.allclose(end.p_d, p_c) and np.allclose(end.v_d, v_c) and np.allclose(end.n_d, n_c)
    assert np.allclose(end.w_d, 0, atol=1e-12)  # the normal arrives at rest
    mid = sp.at(0.25)
    assert np.allclose(np.linalg.norm(mid.n_d, axis=1), 1.0)


def test_slew_limit_bounds_the_turn():
    a = np.array([[1.0, 0.0, 0.0]])
    b = np.array([[0.0, 1.0, 0.0]])
    out = slew_limit(a, b, 0.1)
    assert np.isclose(np.arccos(out[0] @ a[0]), 0.1)
    assert np.allclose(slew_limit(a, a, 0.1), a)
