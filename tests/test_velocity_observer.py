"""The velocity observer (estimator/velocity_observer.py, theory sec. 6): its covariance algebra against numpy,
the GNSS latency it estimates, the attitude it gives with late fixes, and the edge rule that keeps a
rotorcraft's VFR_HUD airspeed out of it."""

import math

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, estimate, metrics
from gyrovert.estimator import kernel as K
from gyrovert.estimator import velocity_observer as V
from gyrovert.estimator.complementary import (
    coefficients,
    initial_state_vector,
    observer_accel_bias_m_s2,
    observer_gnss_noise_scale,
)
from gyrovert.estimator.types import Status
from gyrovert.sim.vfc.virtual_fc import synthetic_source
from tests.support.paths import shared_data_file

RATE_HZ = 200.0


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def test_covariance_step_is_phi_p_phi_transposed_plus_noise():
    rng = np.random.default_rng(3)
    c = coefficients(FilterParams())
    s = [0.0] * K.N_STATE
    b = K.S_OBS
    n = V.N_ERR
    a = rng.normal(size=(n, n))
    p0 = a @ a.T
    s[b + V.O_P:b + V.O_P + n * n] = p0.ravel().tolist()
    int_r = rng.normal(size=(3, 3)) * 0.02
    int_f = rng.normal(size=3) * 0.2
    int_rw = rng.normal(size=(3, 3)) * 0.01  # int R[k, i] omega_i dt
    s[b + V.O_IT] = 0.02
    s[b + V.O_IR:b + V.O_IR + 9] = int_r.ravel().tolist()
    s[b + V.O_IF:b + V.O_IF + 3] = int_f.tolist()
    s[b + V.O_IRW:b + V.O_IRW + 9] = int_rw.ravel().tolist()
    V._propagate_covariance(s, b, c)
    phi = np.eye(n)
    phi[0:3, 6:9] = -int_r
    phi[3:6, 0:3] = -_skew(int_f)
    phi[3:6, 6:9] = 0.5 * _skew(int_f) @ int_r
    phi[3:6, 10:13] = -int_r  # the accelerometer bias, rotated into NED
    phi[0:3, V.N_S:] = -int_rw  # the gyro scale factors: a rate error diag(omega) dk, like a bias
    phi[3:6, V.N_S:] = 0.5 * _skew(int_f) @ int_rw
    expected = phi @ p0 @ phi.T
    q_t = c.observer_gyro_noise_rad_sqrt_s ** 2 * 0.02
    q_v = c.observer_accel_noise_m_s_sqrt_s ** 2 * 0.02
    q_b = c.gyro_bias_walk_rad_s_sqrt_s ** 2 * 0.02
    q_ba = c.accel_bias_walk_m_s2_sqrt_s ** 2 * 0.02
    expected += np.diag([q_t] * 3 + [q_v] * 3 + [q_b] * 3 + [0.0] + [q_ba] * 3 + [0.0] * 3)
    got = np.array(s[b + V.O_P:b + V.O_P + n * n]).reshape(n, n)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12)
    assert s[b + V.O_IT] == 0.0  # the accumulators restart


def _late_turns(latency_s: float, noise_m_s: float = 0.1):
    """The synthetic S-turns with GNSS velocity at 10 Hz, each fix delivered ``latency_s`` after it was measured."""
    src = synthetic_source("turns", seed=0, rate_hz=RATE_HZ)
    n = len(src.t_s)
    vel = np.full((n, 3), np.nan)
    rng = np.random.default_rng(7)
    lag = int(round(latency_s * RATE_HZ))
    for i in range(0, n - lag, 20):
        vel[i + lag] = src.vel_ned_m_s[i] + rng.normal(0.0, noise_m_s, 3)
    return src, vel


@pytest.mark.parametrize("latency_s", [0.05, 0.15])
def test_latency_is_estimated_and_the_tilt_follows(latency_s):
    src, vel = _late_turns(latency_s)
    est = estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, FilterParams(), vel_ned_m_s=vel)
    assert ((est.status & Status.VELOCITY_OBSERVER) > 0)[-1], "the observer should run at the end of the flight"
    lat = est.final_state.memory[K.S_OBS + V.O_L - K.S_IW]
    # measured 0.05 -> 0.06 and 0.15 -> 0.16 s (the 0.1 m/s noise of the fixes)
    assert abs(lat - latency_s) < 0.03, f"latency estimated {lat:.3f} s, flown {latency_s} s"
    err = np.degrees(metrics.inclination_error_rad(est.q, src.q_true))
    late = src.t_s - src.t_s[0] > 20.0
    # measured 0.23 and 0.24 deg RMSE over the last 20 s (the gated filter alone: 1.01 and 1.31)
    assert math.sqrt(np.mean(err[late] ** 2)) < 0.4


def test_observer_off_is_the_gated_filter_alone():
    src, vel = _late_turns(0.1)
    on = estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, FilterParams(), vel_ned_m_s=vel)
    off = estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, FilterParams(velocity_observer=False), vel_ned_m_s=vel)
    assert not ((off.status & Status.VELOCITY_OBSERVER) > 0).any()
    assert ((on.status & Status.VELOCITY_OBSERVER) > 0).mean() > 0.5


def test_streaming_equals_batch_with_the_observer_running():
    src, vel = _late_turns(0.1)
    p = FilterParams()
    c = coefficients(p)
    s = initial_state_vector(p)
    batch = estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, p, vel_ned_m_s=vel, backend="python")
    q = np.empty((len(src.t_s), 4))
    for i in range(len(src.t_s)):
        K.step(s, c, src.t_s[i], *src.gyro_rad_s[i], *src.accel_m_s2[i], math.nan, *vel[i])
        q[i] = s[K.S_QW:K.S_QW + 4]
    np.testing.assert_allclose(q, batch.q, atol=1e-12)


def test_a_rotorcraft_tlog_gives_no_airspeed_aiding():
    from gyrovert.mavlink_bridge.logs import read_log

    log = read_log(shared_data_file("ardupilot_sitl/arducopter_sitl_moderate.tlog"))
    assert log.imu.airspeed_m_s is None
    assert any("rotorcraft" in n for n in log.counts.notes)
    plane = read_log(shared_data_file("ardupilot_sitl/arduplane_sitl_turns_short.tlog"))
    assert plane.imu.airspeed_m_s is not None


def test_the_observer_starts_with_the_gyro_bias_known_as_well_as_the_rest_measured_it():
    """After a rest the bias is the mean gyro over it: its sigma is the rest's sample noise over the samples
    averaged, plus the bias walk since; without a rest, ``gyro_bias_sigma_rad_s`` (what a boot calibration
    leaves; the ArduPlane SITL take-off: 0.64 -> 0.44 deg tilt RMSE once the observer no longer started with
    0.67 deg/s of bias doubt after a rest; the suite's starts in flight on target 87.5 -> 93.5 % with 0.3
    instead of 0.67 deg/s), never more than a third of the bias limit."""
    p = FilterParams()
    c = coefficients(p)
    s = initial_state_vector(p)
    assert K._bias_sigma(s, c, 100.0) == pytest.approx(p.gyro_bias_sigma_rad_s)
    loose = FilterParams(gyro_bias_sigma_rad_s=1.0)
    assert K._bias_sigma(s, coefficients(loose), 100.0) == pytest.approx(loose.bias_limit_rad_s / 3.0)
    sigma = 0.002  # rad/s per sample and axis
    s[K.S_NGYR] = 2.0 * sigma ** 2  # two axes
    s[K.S_NOISE_DT] = 0.005
    s[K.S_NOISE_T] = 4.0
    s[K.S_REST_LAST_T] = 50.0
    expected_rest = sigma * math.sqrt(0.005 / min(4.0, p.bias_rest_tau_s))
    assert K._bias_sigma(s, c, 50.0) == pytest.approx(expected_rest)
    later = math.sqrt(expected_rest ** 2 + p.gyro_bias_walk_rad_s_sqrt_s ** 2 * 400.0)
    assert K._bias_sigma(s, c, 450.0) == pytest.approx(later)
    assert K._bias_sigma(s, c, 1e9) == pytest.approx(p.gyro_bias_sigma_rad_s)  # never more than without a rest


def _two_minutes_of_s_turns():
    """The synthetic S-turns for two minutes with a MEMS part's noise, GNSS velocity at 10 Hz (0.1 m/s) 0.1 s late."""
    src = synthetic_source("turns", duration_s=120.0, seed=0, rate_hz=RATE_HZ, gyro_arw_rad_sqrt_s=2e-4,
                           accel_vrw_m_s_sqrt_s=2e-3)
    n = len(src.t_s)
    vel = np.full((n, 3), np.nan)
    rng = np.random.default_rng(7)
    for i in range(0, n - 20, 20):
        vel[i + 20] = src.vel_ned_m_s[i] + rng.normal(0.0, 0.1, 3)
    return src, vel


def _s_turn_fixes(src, sigma_m_s: float) -> np.ndarray:
    n = len(src.t_s)
    vel = np.full((n, 3), np.nan)
    rng = np.random.default_rng(7)
    for i in range(0, n - 20, 20):
        vel[i + 20] = src.vel_ned_m_s[i] + rng.normal(0.0, sigma_m_s, 3)
    return vel


def test_a_receiver_noisier_than_declared_shows_in_the_innovations():
    """The two minutes of S-turns with GNSS velocity noise of 0.6 m/s, twice the declared ``gnss_vel_sigma_m_s``
    (0.3). The normalised innovations average more than 3 and the observer scales the fixes' variance up
    (measured 2.75 of the true 4); the tilt over the last minute is then 0.157 deg RMSE, against 0.141 with
    0.6 declared and 0.170 before the scale followed the innovations. A receiver better than declared leaves
    the declared noise as it is (the scale never goes below 1)."""
    src, _ = _two_minutes_of_s_turns()
    late = src.t_s - src.t_s[0] > 60.0
    rmse = {}
    for declared in (0.3, 0.6):
        est = estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, FilterParams(gnss_vel_sigma_m_s=declared),
                       vel_ned_m_s=_s_turn_fixes(src, 0.6))
        err = np.degrees(metrics.inclination_error_rad(est.q, src.q_true))
        rmse[declared] = math.sqrt(np.mean(err[late] ** 2))
        if declared == 0.3:
            assert 2.0 < observer_gnss_noise_scale(est.final_state) <= 4.0
    assert rmse[0.3] < 1.15 * rmse[0.6], f"{rmse[0.3]:.3f} deg with the scale, {rmse[0.6]:.3f} declared"
    est = estimate(src.t_s, src.gyro_rad_s, src.accel_m_s2, FilterParams(), vel_ned_m_s=_s_turn_fixes(src, 0.1))
    assert observer_gnss_noise_scale(est.final_state) == 1.0


@pytest.mark.parametrize("bias_m_s2", [(0.12, -0.06, 0.05), (-0.08, 0.10, -0.04)])
def test_an_accelerometer_bias_is_learnt_in_turns_and_kept_out_of_the_tilt(bias_m_s2):
    """Two minutes of S-turns (386 deg of heading change; a MEMS part's noise, GNSS at 10 Hz 0.1 s late) with a
    constant accelerometer bias added. Held at one attitude the bias and a tilt of ``b / g`` look alike; the
    turns rotate the bias with the body and not the tilt error, so the fixes tell them apart. Measured: the
    estimate within 0.02 m/s^2 per axis, the tilt 0.15 / 0.17 deg RMSE over the last minute against 0.66 / 0.65
    (the bias's ``b / g``) with the bias left out (``accel_bias_sigma_m_s2=0``)."""
    src, vel = _two_minutes_of_s_turns()
    accel = src.accel_m_s2 + np.asarray(bias_m_s2)
    late = src.t_s - src.t_s[0] > 60.0
    rmse = {}
    for sigma in (0.1, 0.0):
        est = estimate(src.t_s, src.gyro_rad_s, accel, FilterParams(accel_bias_sigma_m_s2=sigma), vel_ned_m_s=vel)
        err = np.degrees(metrics.inclination_error_rad(est.q, src.q_true))
        rmse[sigma] = math.sqrt(np.mean(err[late] ** 2))
        if sigma > 0.0:
            np.testing.assert_allclose(observer_accel_bias_m_s2(est.final_state), bias_m_s2, atol=0.03)
    floor = math.degrees(math.atan(math.hypot(*bias_m_s2[:2]) / 9.80665))
    assert rmse[0.0] > 0.7 * floor, f"without the bias state the tilt should carry b / g: {rmse[0.0]:.2f} deg"
    assert rmse[0.1] < 0.35 * rmse[0.0], f"tilt {rmse[0.1]:.2f} deg with the bias state, {rmse[0.0]:.2f} without"


@pytest.mark.parametrize("scale", [(0.008, -0.006, 0.007), (-0.005, 0.010, -0.008)])
def test_the_gyros_scale_factors_are_learnt_and_kept_out_of_the_tilt(scale):
    """The same two minutes of S-turns with the gyro's scale factors off by 0.5-1 % per axis. Without the
    states (``gyro_scale_sigma=0``) the rate error ``k omega`` comes and goes with every turn and the bias
    state cannot follow it; as states each turn entry and roll reversal measures them. Measured:
    the tilt 0.063 / 0.074 deg RMSE over the last minute against 0.303 / 0.232 without the states; the x scale
    factor (the roll axis, the largest rates) 0.79 / -0.56 % for 0.8 / -0.5 %."""
    src, vel = _two_minutes_of_s_turns()
    gyro = src.gyro_rad_s * (1.0 + np.asarray(scale))
    late = src.t_s - src.t_s[0] > 60.0
    rmse = {}
    for k in (None, 0.0):
        est = estimate(src.t_s, gyro, src.accel_m_s2, FilterParams(gyro_scale_sigma=k), vel_ned_m_s=vel)
        err = np.degrees(metrics.inclination_error_rad(est.q, src.q_true))
        rmse[k] = math.sqrt(np.mean(err[late] ** 2))
        learnt = np.asarray(est.final_state.memory[K.S_OBS + V.O_SG - K.S_IW:][:3])
        if k is None:
            assert abs(learnt[0] - scale[0]) < 0.002, f"x scale factor {learnt[0]:.4f}, flown {scale[0]}"
            assert np.all(np.sign(learnt) == np.sign(scale)), f"scale factors {learnt}, flown {scale}"
        else:
            assert np.all(learnt == 0.0), "gyro_scale_sigma=0 says the gyro is calibrated: no states"
    assert rmse[None] < 0.4 * rmse[0.0], f"tilt {rmse[None]:.3f} deg with the states, {rmse[0.0]:.3f} without"


def test_the_autopilots_own_velocity_keeps_the_sensor_error_states_out():
    """GLOBAL_POSITION_INT and vehicle_local_position are the autopilot's estimate, integrated with its own
    attitude: a bias fitted to them learns the autopilot's tilt error (ArduPlane SITL 0.397 -> 0.487 deg), and
    so do gyro scale factors (0.276 -> 0.377), so the readers' source rule turns both off unless the user set
    them; a raw receiver's velocity keeps them."""
    from gyrovert.mavlink_bridge.live.decode import (
        AUTOPILOT_VELOCITY_MAX_LATENCY_S,
        VELOCITY_FROM_AUTOPILOT,
        with_velocity_source,
    )

    assert FilterParams().resolved_accel_bias_sigma_m_s2 == pytest.approx(0.1)
    auto = with_velocity_source(FilterParams(), VELOCITY_FROM_AUTOPILOT)
    assert auto.resolved_accel_bias_sigma_m_s2 == 0.0
    assert auto.gnss_max_latency_s == AUTOPILOT_VELOCITY_MAX_LATENCY_S
    assert with_velocity_source(FilterParams(accel_bias_sigma_m_s2=0.05),
                                VELOCITY_FROM_AUTOPILOT).accel_bias_sigma_m_s2 == 0.05
    assert with_velocity_source(FilterParams(), None).resolved_accel_bias_sigma_m_s2 == pytest.approx(0.1)
    with pytest.raises(ValueError, match="accel_bias_sigma_m_s2"):
        FilterParams(accel_bias_sigma_m_s2=-0.1)
    assert FilterParams().resolved_gyro_scale_sigma == pytest.approx(0.01 / math.sqrt(3.0))
    assert auto.resolved_gyro_scale_sigma == 0.0
    assert with_velocity_source(FilterParams(gyro_scale_sigma=0.004),
                                VELOCITY_FROM_AUTOPILOT).resolved_gyro_scale_sigma == 0.004
    with pytest.raises(ValueError, match="gyro_scale_sigma"):
        FilterParams(gyro_scale_sigma=math.nan)


def _started_observer(t0_s: float, latency_s: float, accel_n_m_s2: float):
    """An observer started at ``t0_s`` in level flight north at 50 m/s, accelerating north (the start's fix
    carried forward by ``latency_s``); :func:`_fly` flies it on."""
    p = FilterParams()
    c = coefficients(p)
    s = initial_state_vector(p)
    b = K.S_OBS
    g = p.gravity_m_s2
    V.obs_start(s, b, c, t0_s, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 50.0, 0.0, 0.0, math.radians(2.0), latency_s,
                accel_n_m_s2, 0.0, 0.0, 0.001)
    return c, s, b, g


def _fly(s, b, c, g: float, t_from: float, t_to: float, accel_n_m_s2: float) -> float:
    """IMU samples at 400 Hz from ``t_from`` to ``t_to``, level, accelerating north; returns the last time."""
    t = t_from
    while t < t_to - 1e-9:
        t += 0.0025
        V.obs_propagate(s, b, c, t, 0.0025, 0.0, 0.0, 0.0, accel_n_m_s2, 0.0, -g)
    return t


def test_a_fix_from_before_the_observers_start_is_left_out():
    """A fix measures the velocity a latency before it arrives; right after a start the observer's memory of its
    velocity (the ring buffer) does not reach back that far, so the fix would be compared with the velocity at
    the start and, accelerating, read as a shorter latency. Such a fix is left out: nothing changes, and it is
    not counted as rejected. Measured on the suite's f16/loop/1 started at 10 s (0.19 s of latency, 4 g): the
    latency went to 0.07 +- 0.02 s within a second of the start and the tilt kept 1.7-2 deg for 20 s; with the
    rule 0.11 +- 0.06 s and 1.0-1.5 deg, and the starts anywhere on target 3903 -> 3918 of 4060."""
    lat = 0.1
    c, s, b, g = _started_observer(10.0, lat, 5.0)
    t = _fly(s, b, c, g, 10.0, 10.05, 5.0)  # 50 ms of memory: the fix's time of validity (t - 0.1 s) is before it
    before = list(s[b + V.O_VN:b + V.O_VN + 3]) + [s[b + V.O_L], s[b + V.O_P + 9 * (V.N_ERR + 1)]]
    assert V.obs_fix(s, b, c, t, 51.0, 0.0, 0.0)
    after = list(s[b + V.O_VN:b + V.O_VN + 3]) + [s[b + V.O_L], s[b + V.O_P + 9 * (V.N_ERR + 1)]]
    assert after == before
    assert s[b + V.O_N_FIX] == 0.0 and s[b + V.O_N_REJ] == 0.0
    t = _fly(s, b, c, g, t, 10.3, 5.0)  # now the memory reaches the fix's time: it is used
    v_then = 50.0 + 5.0 * (t - lat - 10.0) + 5.0 * lat  # the start's velocity was carried forward by the prior
    assert V.obs_fix(s, b, c, t, v_then, 0.0, 0.0)
    assert s[b + V.O_N_FIX] == 1.0


def test_a_fix_that_arrives_in_an_imu_gap_is_taken_as_arrived_in_it():
    """A fix that arrives while the IMU is silent comes with the first sample after the gap; taken at that
    sample's time it is up to the gap later than its latency says, metres per second in a turn. It is taken as
    arrived halfway through the gap's unmeasured part, the rest of that time as noise along the acceleration.
    The synthetic S-turns (fixes at 10 Hz, 0.1 s late) with a 0.4-s gap placed every 0.5 s from 20 to 35.5 s:
    the tilt's max over the 3 s from the gap measured 0.67 deg on average and 1.11 at worst (at the sample's time:
    0.82 and 4.17). In the suite A4/rollrev/1's max went 2.67 -> 1.23 deg."""
    src, vel = _late_turns(0.1, noise_m_s=0.0)
    t = src.t_s - src.t_s[0]
    worst = []
    for g0 in np.arange(20.0, 36.0, 0.5):
        gap = (t > g0) & (t < g0 + 0.4)
        v = vel.copy()
        inside = np.flatnonzero(gap & np.isfinite(vel[:, 0]))
        v[np.flatnonzero(~gap & (t >= g0 + 0.4))[0]] = vel[inside[-1]]  # the last one to arrive wins the row
        keep = ~gap
        est = estimate(src.t_s[keep], src.gyro_rad_s[keep], src.accel_m_s2[keep], FilterParams(), vel_ned_m_s=v[keep])
        err = np.degrees(metrics.inclination_error_rad(est.q, src.q_true[keep]))
        worst.append(err[(t[keep] >= g0) & (t[keep] < g0 + 3.0)].max())
    assert max(worst) < 1.5, f"worst {max(worst):.2f} deg after a gap"
    assert np.mean(worst) < 0.75, f"mean of the maxima {np.mean(worst):.3f} deg"


@pytest.mark.parametrize("curvature_deg_s3", [0.0, 1167.0, 1500.0])
def test_the_gap_variance_covers_a_rate_that_bends_inside_the_gap(curvature_deg_s3):
    """A pitch rate along a parabola with a 0.3-s gap (1167 deg/s^3: a trough, the rate back where it was, as in
    c172x/loop/0): the line between the gap's
    end rates misses the attitude by ``c h^3 / 6``, more than the end rates' own term ``0.5 h |dw|``; the sigma the
    step adds to the attitude covariance from the rate's slope before the gap is that miss (within 10 %, so the next
    fixes correct the attitude rather than learn it as a bias), and with no bend it is the line's own term."""
    s = [0.0] * K.N_STATE
    b = K.S_OBS
    dt, h = 1.0 / 400.0, 0.3
    a0, curv = math.radians(-350.0), math.radians(curvature_deg_s3)

    def rate(t):
        return math.radians(40.0) + a0 * t + curv * t * t
    times = np.arange(-0.2, 0.0 + 1e-12, dt)
    V._set_previous(s, b, 0.0, rate(times[0]), 0.0, 0.0, 0.0, -9.8)
    s[b + V.O_LW:b + V.O_LW + 3] = [0.0, rate(times[0]), 0.0]
    for t in times[1:]:  # samples up to the gap, at 400 Hz
        V._step_error(s, b, dt, False, 0.0, rate(t), 0.0, 0.0, 0.0, -9.8)
    for i in range(3):
        s[b + V.O_P + i * (V.N_ERR + 1)] = 0.0
    V._step_error(s, b, h, True, 0.0, rate(h), 0.0, 0.0, 0.0, -9.8)  # the first sample after the gap
    sigma = math.sqrt(s[b + V.O_P + 1 * (V.N_ERR + 1)])
    ts = np.linspace(0.0, h, 3001)
    line_error = abs(0.5 * h * (rate(0.0) + rate(h)) - np.trapezoid([rate(t) for t in ts], ts))
    line_term = 0.5 * h * abs(rate(h) - rate(0.0))
    if curvature_deg_s3 == 0.0:
        # the slope is known, the bend is not: a straight rate leaves the slope's term, (a0 - chord) h^2 / 6 = 0
        assert sigma == pytest.approx(line_term, rel=0.02, abs=1e-5)
    else:
        assert line_error > line_term
        assert sigma == pytest.approx(line_error, rel=0.1)
