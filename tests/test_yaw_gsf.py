"""The Gaussian sum of yaw hypotheses (estimator/yaw_gsf.py): it finds a heading from small accelerations, it
does not claim one from GNSS noise, and a hover no longer aligns its heading on that noise."""

import math

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, estimate, metrics
from gyrovert.estimator import kernel as K
from gyrovert.estimator import yaw_gsf as G
from gyrovert.estimator.complementary import coefficients
from gyrovert.estimator.types import Status

FIX_DT_S = 0.2  # 5 Hz
SIGMA_V = 0.2  # m/s, the fixes' noise


def _run_gsf(accel_ne_m_s2: np.ndarray, yaw_offset_rad: float, seed: int, leak_m_s2=(0.0, 0.0), state=None):
    """Feed the sum one interval per row of true horizontal acceleration; the filter's frame is turned by
    ``-yaw_offset_rad`` from the truth (what the sum must find), its tilt leaks ``leak_m_s2`` of gravity into
    the horizontal specific force it gives (in its own frame), and each fix carries SIGMA_V of noise."""
    rng = np.random.default_rng(seed)
    c = coefficients(FilterParams(gnss_max_latency_s=0.02))
    s = state if state is not None else [0.0] * G.GSF_SIZE
    v = np.zeros(2)
    G.gsf_start(s, 0, *(v + rng.normal(0.0, SIGMA_V, 2)), c.gnss_vel_sigma_m_s,
                c.gravity_m_s2 * math.sin(G.GSF_TILT_SIGMA_RAD))
    cy, sy = math.cos(-yaw_offset_rad), math.sin(-yaw_offset_rad)
    variances = []
    for a in accel_ne_m_s2:
        m = a * FIX_DT_S  # the interval's specific force, seen in the filter's (turned) frame
        mn, me = cy * m[0] - sy * m[1] - leak_m_s2[0] * FIX_DT_S, sy * m[0] + cy * m[1] - leak_m_s2[1] * FIX_DT_S
        v = v + a * FIX_DT_S
        z = v + rng.normal(0.0, SIGMA_V, 2)
        G.gsf_fix(s, 0, c, mn, me, FIX_DT_S, z[0], z[1])
        variances.append(G.gsf_yaw(s, 0)[1])
    return G.gsf_yaw(s, 0), np.array(variances)


def _gusts(n: int, sigma_m_s2: float, seed: int) -> np.ndarray:
    """Horizontal accelerations of a multicopter holding position in gusts: correlated over about a second."""
    rng = np.random.default_rng(seed)
    a = np.zeros((n, 2))
    for k in range(1, n):
        a[k] = 0.8 * a[k - 1] + rng.normal(0.0, sigma_m_s2 * 0.6, 2)
    return a


def test_small_accelerations_add_up_to_the_heading():
    for offset_deg, seed in ((70.0, 1), (-150.0, 2), (5.0, 3)):
        (psi, var), _ = _run_gsf(_gusts(300, 1.5, seed), math.radians(offset_deg), seed)
        err = math.degrees(math.atan2(math.sin(psi - math.radians(offset_deg)),
                                      math.cos(psi - math.radians(offset_deg))))
        assert var < G.GSF_YAW_SIGMA_OK_RAD ** 2, (offset_deg, math.degrees(math.sqrt(var)))
        assert abs(err) < 10.0, (offset_deg, err)


def test_a_tilted_gated_filter_gets_its_heading_and_its_tilt():
    """Before a heading a multicopter's gated filter holds its thrust axis, leant off the vertical: here 6 deg
    (1 m/s^2 of gravity in the horizontal specific force it gives). Each model's own tilt state takes it: the yaw
    comes out within 0.3 deg and the tilt within 0.02 m/s^2 (0.1 deg) on these three (measured); the sum without
    tilt states was 4.0, 10.6 and 2.1 deg off in yaw, and had no tilt to give."""
    for offset_deg, seed, leak in ((70.0, 1, (1.0, 0.0)), (-150.0, 2, (-0.6, 0.8)), (5.0, 3, (0.0, -1.0))):
        s = [0.0] * G.GSF_SIZE
        (psi, var), _ = _run_gsf(_gusts(300, 1.5, seed), math.radians(offset_deg), seed, leak, s)
        err = math.degrees(math.atan2(math.sin(psi - math.radians(offset_deg)),
                                      math.cos(psi - math.radians(offset_deg))))
        assert var < G.GSF_YAW_SIGMA_OK_RAD ** 2 and abs(err) < 3.0, (offset_deg, err)
        co, so = math.cos(math.radians(offset_deg)), math.sin(math.radians(offset_deg))
        truth = (co * leak[0] - so * leak[1], so * leak[0] + co * leak[1])  # the leak in NED
        bn, be = G.gsf_tilt(s, 0, psi)
        assert math.hypot(bn - truth[0], be - truth[1]) < 0.1, (offset_deg, (bn, be), truth)


def test_the_gated_filters_own_tilt_corrections_move_every_model_with_it():
    """A correction of the gated tilt between two fixes changes the specific force the models are given by the
    same amount: each model's tilt state takes it off in its own yaw, so nothing is learnt twice."""
    s = [0.0] * G.GSF_SIZE
    G.gsf_start(s, 0, 0.0, 0.0, 0.2, 1.0)
    G.gsf_shift_tilt(s, 0, 0.3, -0.1)
    for i in range(G.GSF_MODELS):
        m = G.G_M + i * G.G_STRIDE
        cp, sp = math.cos(s[m + G.G_PSI]), math.sin(s[m + G.G_PSI])
        assert s[m + G.G_BN] == pytest.approx(-(cp * 0.3 + sp * 0.1))
        assert s[m + G.G_BE] == pytest.approx(-(sp * 0.3 - cp * 0.1))


def test_noise_alone_claims_no_heading():
    (_psi, _var), variances = _run_gsf(np.zeros((600, 2)), math.radians(40.0), 4)  # two minutes, no motion
    assert np.all(variances > G.GSF_YAW_SIGMA_OK_RAD ** 2)


def _noisy_hover(duration_s: float = 60.0, rate_hz: float = 200.0, seed: int = 5, fix_dt_s: float = FIX_DT_S):
    """Level, still, yaw 0: the IMU with noise, GNSS velocity every ``fix_dt_s`` (5 Hz) with 0.2 m/s of noise
    (the filter assumes 0.3), no airspeed."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * rate_hz)
    t = np.arange(n) / rate_hz
    gyro = rng.normal(0.0, 0.0017 * math.sqrt(rate_hz), (n, 3)) + np.array([0.002, -0.003, 0.001])
    accel = np.array([0.0, 0.0, -9.80665]) + rng.normal(0.0, 0.05 * math.sqrt(rate_hz / 200.0), (n, 3))
    vel = np.full((n, 3), np.nan)
    every = int(round(rate_hz * fix_dt_s))
    vel[::every] = rng.normal(0.0, 0.2, (len(vel[::every]), 3))
    q_true = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return t, gyro, accel, vel, q_true


def test_a_hover_in_gnss_noise_aligns_no_heading_and_keeps_its_tilt():
    # before the sum, a pair of heading windows differing by 1 m/s of noise aligned the heading (and the tilt with
    # it) on nothing, in every one of these hovers, and the tilt went 1.5-5.2 deg off
    for seed in range(5, 10):
        t, gyro, accel, vel, q_true = _noisy_hover(seed=seed)
        est = estimate(t, gyro, accel, FilterParams(), vel_ned_m_s=vel)
        assert est.final_state.memory[K.S_HEAD_KNOWN - K.S_IW] == 0.0, seed
        assert not np.any(est.status & Status.VELOCITY_OBSERVER), seed
        err = np.degrees(metrics.inclination_error_rad(est.q, q_true))
        assert err[t > 5.0].max() < 1.5, (seed, err[t > 5.0].max())


def test_gnss_at_10_hz_does_not_close_the_gate_before_a_hover():
    """The suite's F450/hover/2 with its GNSS at 10 Hz instead of 5: velocity-aided, the gate's norm statistic is
    the intervals' mean over the window that bounds its GNSS noise. The low-pass's own norm took each 0.1-s
    interval's differenced-fix noise (0.69 m/s^2 against 0.16 at 5 Hz, threshold 0.5), closed the gate on the
    ground at 6.1 s, and the recovery at the take-off took the thrust axis in: 5.0 deg (measured)."""
    pytest.importorskip("jsbsim")
    from dataclasses import replace

    from gyrovert.sim.bench import suite as S

    spec = next(r for r in S.run_list("full", "all") if r.run_id == "F450/hover/2")
    imu_name, overrides, sensors = S.drawn_conditions(spec, {})
    flight, streams = S.fly_and_measure(spec, imu_name, overrides, replace(sensors, gnss_rate_hz=10.0))
    imu = streams.imu
    est = estimate(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, FilterParams(), airspeed_m_s=streams.airspeed_m_s,
                   vel_ned_m_s=streams.vel_ned_m_s)
    t = imu.t_s - imu.t_s[0]
    assert not np.any(est.status[(t > 6.0) & (t < 8.0)] & Status.GATED), "the gate closed on the ground"
    err = np.degrees(metrics.inclination_error_rad(est.q, flight.q[imu.kept]))
    assert err[t >= 5.0].max() < 1.5, f"tilt {err[t >= 5.0].max():.2f} deg (5.0 with the gate closed)"


def test_a_dash_with_a_gnss_dropout_right_after_it():
    """The suite's F450/dash/2 (JSBSim's F450, BMI088-class IMU): the first dash accelerates to 11 m/s by 10 s and
    GNSS drops out 10.1-12.0 s. Before the models had their own tilt states, the heading was not known yet at the
    dropout, and with the raw accelerometer taken after the 1-s aiding timeout the tilt took in the end of the
    dash's acceleration (3.2 deg over 12-15 s; 1.37 coasted on the gyro). Now the heading is found at 8.7 s,
    the observer starts with the last interval's acceleration, and coasts through the dropout."""
    pytest.importorskip("jsbsim")
    from gyrovert.sim.bench import suite as S

    spec = next(r for r in S.run_list("full", "all") if r.run_id == "F450/dash/2")
    imu_name, overrides, sensors = S.drawn_conditions(spec, {})
    assert sensors.gnss_dropouts and abs(sensors.gnss_dropouts[0][0] - 10.1) < 0.1, "the drawn dropout moved"
    flight, streams = S.fly_and_measure(spec, imu_name, overrides, sensors)
    imu = streams.imu
    est = estimate(imu.t_s, imu.gyro_rad_s, imu.accel_m_s2, FilterParams(), airspeed_m_s=streams.airspeed_m_s,
                   vel_ned_m_s=streams.vel_ned_m_s)
    err = np.degrees(metrics.inclination_error_rad(est.q, flight.q[imu.kept]))
    t = imu.t_s - imu.t_s[0]
    during = (t >= 11.0) & (t < 15.0)
    assert ((est.status[during] & Status.VELOCITY_OBSERVER) > 0).all(), "the observer should run from before it"
    assert err[t >= 10.0].max() < 1.5, f"tilt {err[t >= 10.0].max():.2f} deg from 10 s on (3.0 before)"


def test_a_models_predict_and_update_are_the_kalman_filters_equations():
    """One model's 5 x 5 covariance through a prediction and a fix, against numpy: ``F P F^T + Q`` with
    ``F = I + [[0, 0, -re, T, 0], [0, 0, rn, 0, T], 0, 0, 0]``, then ``K = P H^T (H P H^T + R)^-1`` with
    ``H = [I2 0]``, the state moved by ``K y`` and ``P <- (I - K H) P``."""
    rng = np.random.default_rng(11)
    a = rng.normal(size=(G.G_X, G.G_X))
    p0 = a @ a.T + np.eye(G.G_X)
    x0 = np.array([0.3, -0.2, 0.7, 0.05, -0.1])
    s = [0.0] * G.GSF_SIZE
    m = G.G_M
    s[m:m + G.G_X] = x0.tolist()
    s[m + G.G_P:m + G.G_P + G.G_X * G.G_X] = p0.ravel().tolist()
    s[m + G.G_W] = 1.0
    mn, me, dt, q_v, q_psi, q_b = 0.4, -0.3, 0.2, 0.01, 0.002, 0.003
    G._predict(s, m, mn, me, dt, q_v, q_psi, q_b)
    rn = math.cos(x0[2]) * mn - math.sin(x0[2]) * me
    re = math.sin(x0[2]) * mn + math.cos(x0[2]) * me
    f = np.eye(G.G_X)
    f[0, 2], f[0, 3], f[1, 2], f[1, 4] = -re, dt, rn, dt
    p1 = f @ p0 @ f.T + np.diag([q_v, q_v, q_psi, q_b, q_b])
    x1 = x0 + np.array([rn + x0[3] * dt, re + x0[4] * dt, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(np.array(s[m + G.G_P:m + G.G_P + 25]).reshape(5, 5), p1, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(s[m:m + G.G_X], x1, rtol=1e-12, atol=1e-12)
    z, r = np.array([1.1, -0.4]), 0.04
    G._update(s, m, z[0], z[1], r)
    h = np.zeros((2, G.G_X))
    h[0, 0] = h[1, 1] = 1.0
    k = p1 @ h.T @ np.linalg.inv(h @ p1 @ h.T + r * np.eye(2))
    x2 = x1 + k @ (z - h @ x1)
    x2[2] = x2[2] - 2.0 * math.pi * math.floor((x2[2] + math.pi) / (2.0 * math.pi))
    p2 = (np.eye(G.G_X) - k @ h) @ p1
    np.testing.assert_allclose(np.array(s[m + G.G_P:m + G.G_P + 25]).reshape(5, 5), p2, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(s[m:m + G.G_X], x2, rtol=1e-10, atol=1e-12)
