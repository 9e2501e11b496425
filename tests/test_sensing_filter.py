"""The camera and the estimator: against the analytic flight, noiseless and noisy, drag
on and off; the latency; the gate; the seed."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.physics import predict_flight
from paddlecatch.ball.state import BallState
from paddlecatch.exceptions import ConfigError
from paddlecatch.sensing.camera import Camera, CameraConfig, Measurement, noise_covariance
from paddlecatch.sensing.camera_sensor import CameraSensor
from paddlecatch.sensing.estimator import BallFilter, EstimatorConfig, drag_per_mass
from paddlecatch.sensing.flight_model import flight_jacobian, flight_step

G = np.array([0.0, 0.0, -9.81])
P0, V0 = np.array([2.5, 0.4, 1.2]), np.array([-5.0, -0.6, 2.5])
PHYS = PhysicsConfig()
K_DRAG = drag_per_mass(0.507, PHYS.ball_radius, PHYS.ball_mass, PHYS.air_density)


def truth(t, drag):
    """The ball's exact flight at times t (n,) [s]: the parabola, or with drag an
    independent integration (scipy's RK45 to 1e-10): p (n, 3), v (n, 3)."""
    t = np.atleast_1d(t)
    if not drag:
        return P0 + np.outer(t, V0) + 0.5 * np.outer(t**2, G), V0 + np.outer(t, G)

    def rhs(_, y):
        v = y[3:]
        return np.concatenate([v, G - K_DRAG * np.linalg.norm(v) * v])

    sol = solve_ivp(rhs, (0.0, float(t.max())), np.concatenate([P0, V0]), t_eval=t,
                    rtol=1e-10, atol=1e-12)
    return sol.y[:3].T, sol.y[3:].T


def world_truth(t, drag):
    """The world's own flight (its 1 ms semi-implicit Euler, numpy reference engine)."""
    physics = PhysicsConfig(drag=drag, drag_coefficient=K_DRAG / drag_per_mass(
        1.0, PHYS.ball_radius, PHYS.ball_mass, PHYS.air_density))
    t = np.atleast_1d(t)
    path = predict_flight(BallState.at(P0, V0), float(t.max()), physics)
    rows = np.round(t / 1e-3).astype(int)
    return path[rows, 0:3], path[rows, 3:6]


def run_sensor(camera, estimator, drag, duration=0.5, flight=None):
    """Tick a camera sensor along the true flight; returns (t, p_est, v_est, sensor)."""
    sensor = CameraSensor(camera, estimator, PHYS)
    ts = np.arange(int(round(duration / 1e-3))) * 1e-3
    p_true, v_true = (flight or truth)(ts, drag)
    est = [sensor.observe(t, p, v) for t, p, v in zip(ts, p_true, v_true)]
    return ts, np.array([e.p_world for e in est]), np.array([e.v_world for e in est]), sensor


def test_flight_jacobian_matches_finite_differences():
    rng = np.random.default_rng(0)
    for n in (6, 7):
        for _ in range(5):
            x = np.concatenate([rng.normal(size=3), rng.normal(scale=4.0, size=3)])
            if n == 7:
                x = np.append(x, K_DRAG)
            F = flight_jacobian(x, 1e-3, K_DRAG)
            F_fd = np.empty((n, n))
            h = 1e-6
            for j in range(n):
                e = np.zeros(n)
                e[j] = h
                F_fd[:, j] = (flight_step(x + e, 1e-3, G, K_DRAG)
                              - flight_step(x - e, 1e-3, G, K_DRAG)) / (2 * h)
            assert np.max(np.abs(F - F_fd)) < 1e-5


@pytest.mark.parametrize("drag", [False, True])
def test_noiseless_estimate_converges_to_the_analytic_flight(drag):
    camera = CameraConfig(noise_m=1e-6, latency_s=0.02)
    ts, p_est, v_est, _ = run_sensor(camera, EstimatorConfig(drag=drag), drag)
    p_true, v_true = truth(ts, drag)
    late = ts >= 0.15
    # the filter's model is the world's 1 ms semi-implicit Euler step: it differs from
    # the exact flight by g dt / 2 = 5 mm/s in velocity, and t g dt / 2 in position
    assert np.max(np.abs(p_est[late] - p_true[late])) < 2e-3
    assert np.max(np.abs(v_est[late] - v_true[late])) < 0.03


def _errors_and_sigmas(drag, seeds, q_accel):
    """Errors (p and v at t = 0.4 s, now) and their normalised squares over several seeds."""
    nees = []
    errors = []
    for seed in seeds:
        camera = CameraConfig(noise_m=0.003, seed=seed)
        estimator = EstimatorConfig(drag=drag, q_accel=q_accel)
        ts, p_est, v_est, sensor = run_sensor(camera, estimator, drag, 0.401, world_truth)
        p_true, v_true = world_truth(ts[-1:], drag)
        e = np.concatenate([p_est[-1] - p_true[0], v_est[-1] - v_true[0]])
        P = sensor.covariance_now(ts[-1])
        nees.append(float(e @ np.linalg.solve(P, e)))
        errors.append(e)
    return np.array(errors), np.array(nees)


@pytest.mark.parametrize("drag", [False, True])
def test_noisy_estimate_error_is_consistent_with_its_covariance(drag):
    # against the world's flight and without process noise the filter's model is the
    # truth: the normalised squared error (6 dof) averages 6 (accept [3, 10] over 30
    # runs; the start's inflation lowers it a little)
    errors, nees = _errors_and_sigmas(drag, range(30), 1e-9)
    assert 3.0 < float(np.mean(nees)) < 10.0
    # with the default process noise (for spin and a wrong C_d) it is cautious, never
    # overconfident
    errors, nees = _errors_and_sigmas(drag, range(30), EstimatorConfig().q_accel)
    assert 0.5 < float(np.mean(nees)) < 6.0
    assert np.sqrt(np.mean(errors[:, 0:3] ** 2)) < 3e-3  # position [m]
    assert np.sqrt(np.mean(errors[:, 3:6] ** 2)) < 0.03  # velocity [m/s]


def test_latency_is_predicted_across():
    """Measurements 20 ms and 60 ms late: the estimate is still of the ball now."""
    for latency in (0.02, 0.06):
        ts, p_est, _, sensor = run_sensor(CameraConfig(noise_m=1e-6, latency_s=latency),
                                          EstimatorConfig(drag=False), False)
        p_true, _ = truth(ts, False)
        late = ts >= 0.2
        assert np.max(np.linalg.norm(p_est[late] - p_true[late], axis=1)) < 2e-3
        # the ball moves 5.6 m/s: the last measurement itself is latency * 5.6 m behind
        last = sensor.frames[-1]
        lag = np.linalg.norm(last.measurement.p_world - truth(ts[-1:], False)[0][0])
        assert lag > 0.5 * latency * 5.0
        assert last.t - last.measurement.t_capture == pytest.approx(latency, abs=1e-9)


def test_nothing_is_seen_before_the_first_frames():
    camera = CameraConfig(first_seen_s=0.1)
    ts, p_est, _, sensor = run_sensor(camera, EstimatorConfig(), True, 0.3)
    first = sensor.frames[0]
    assert first.measurement.t_capture == pytest.approx(0.1, abs=1e-9)
    assert np.all(np.isnan(p_est[ts < 0.1 + 0.02 + 0.02 - 1e-9]))
    assert not np.any(np.isnan(p_est[-1]))


def test_the_gate_drops_an_injected_outlier():
    f = BallFilter(EstimatorConfig(drag=False), 1e-3, G, 0.0)
    R = np.eye(3) * 0.003**2
    ts = np.arange(0, 0.3, 0.01)
    p_true, _ = truth(ts, False)
    rng = np.random.default_rng(3)
    accepted = []
    for i, (t, p) in enumerate(zip(ts, p_true)):
        z = p + rng.normal(scale=0.003, size=3)
        if i == 15:
            z = z + np.array([0.0, 0.05, 0.0])  # 5 cm off: 17 sigma
        accepted.append(f.update(Measurement(t, t, z, R)))
    assert accepted[15] is False and all(a for i, a in enumerate(accepted) if i != 15)
    assert f.gated == 1 and f.resets == 0
    assert np.linalg.norm(f.x[0:3] - p_true[-1]) < 5e-3


def test_the_filter_restarts_after_its_model_breaks():
    """The ball's motion changes at once (a bounce): gated frames in a row, then a restart."""
    f = BallFilter(EstimatorConfig(drag=False), 1e-3, G, 0.0)
    R = np.eye(3) * 0.003**2
    for t in np.arange(0, 0.2, 0.01):
        f.update(Measurement(t, t, truth(t, False)[0][0], R))
    for t in np.arange(0.2, 0.4, 0.01):  # the ball now flies the other way
        f.update(Measurement(t, t, truth(t, False)[0][0] - 8.0 * (t - 0.2) * V0 / 5.0, R))
    assert f.resets == 1
    assert f.started


def test_same_seed_same_measurements_and_other_seeds_differ():
    def frames(seed, dropout=0.3):
        cam = Camera(CameraConfig(seed=seed, dropout=dropout))
        out = []
        for k, t in enumerate(np.arange(300) * 1e-3):
            m = cam.capture(t, P0 + k * 1e-3 * V0)
            out.append(None if m is None else m.p_world)
        return out

    a, b, c = frames(5), frames(5), frames(6)
    assert all((x is None and y is None) or np.array_equal(x, y) for x, y in zip(a, b))
    assert any((x is None) != (y is None) or (x is not None and not np.array_equal(x, y))
               for x, y in zip(a, c))
    seen = sum(x is not None for x in a)
    assert 10 <= seen <= 28  # 30 frames at 100 Hz, about 30 % dropped
    assert sum(x is not None for x in frames(5, 0.0)) == 30


def test_stereo_noise_grows_with_distance_depth_fastest():
    cfg = CameraConfig(noise_model="stereo", placement=(3.0, 0.0, 1.0),
                       reference_distance_m=2.0, noise_m=0.003)
    near = noise_covariance(cfg, np.array([2.0, 0.0, 1.0]))  # 1 m away along -x
    far = noise_covariance(cfg, np.array([-1.0, 0.0, 1.0]))  # 4 m away
    assert math.sqrt(near[0, 0]) == pytest.approx(0.003 * 0.25, rel=1e-9)  # depth (d/2)^2
    assert math.sqrt(near[1, 1]) == pytest.approx(0.003 * 0.5, rel=1e-9)  # across d/2
    assert math.sqrt(far[0, 0]) == pytest.approx(0.003 * 4.0, rel=1e-9)
    assert math.sqrt(far[2, 2]) == pytest.approx(0.003 * 2.0, rel=1e-9)


def test_drag_as_a_state_learns_a_wrong_assumption():
    """The world's C_d is 0.7, the estimator starts from 0.507 and estimates it."""
    global K_DRAG
    saved = K_DRAG
    K_DRAG = drag_per_mass(0.7, PHYS.ball_radius, PHYS.ball_mass, PHYS.air_density)
    try:
        cfg = EstimatorConfig(estimate_drag=True, drag_sigma=0.3, q_drag=0.0, q_accel=1e-4)
        ts, p_est, v_est, sensor = run_sensor(CameraConfig(noise_m=1e-4), cfg, True, 0.6)
        k_est = sensor.filter.x[6]
        assert k_est == pytest.approx(K_DRAG, rel=0.1)
    finally:
        K_DRAG = saved


@pytest.mark.parametrize("field, kwargs", [
    ("camera.rate_hz", {"rate_hz": 0.0}), ("camera.latency_s", {"latency_s": -0.01}),
    ("camera.noise_m", {"noise_m": 1.0}), ("camera.dropout", {"dropout": 1.0}),
    ("camera.noise_model", {"noise_model": "lidar"}),
    ("camera.placement", {"placement": (1.0, 2.0)}),
])
def test_bad_camera_settings_name_the_field(field, kwargs):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        CameraConfig(**kwargs)


def test_bad_estimator_settings_name_the_field():
    with pytest.raises(ConfigError, match=r"estimator\.drag_coefficient"):
        EstimatorConfig(drag_coefficient=-1.0)
    with pytest.raises(ConfigError, match=r"estimator\.init_frames"):
        EstimatorConfig(init_frames=1)
