"""The default (gated) filter's features, each checked on a seeded simulation with known truth:
bias estimation at rest, aiding in a sustained coordinated turn, the gate and its recovery rule."""

import math

import numpy as np
import pytest

from gyrovert.estimator import FilterParams, Status, estimate, metrics, tuning
from tests.support.synth import SWING, G, coordinated_turn, piecewise_rate_motion, specific_force_frd, static_record

ICM_ARW = tuning.arw_from_deg_s_per_sqrt_hz(2.8e-3)  # ICM-42688 class: 2.8 mdps/sqrt(Hz)
ICM_VRW = tuning.vrw_from_ug_per_sqrt_hz(70.0)  # 70 ug/sqrt(Hz)


def tilt_deg(est, q_true):
    return np.degrees(metrics.inclination_error_rad(est.q, q_true))


def test_gyro_bias_is_learnt_at_rest_and_removes_eq5_error():
    b = math.radians(0.5)
    t, gyro, accel, q = static_record(30.0, 400.0, accel_vrw=ICM_VRW, gyro_arw=ICM_ARW, gyro_bias=(b, -b, 0.5 * b),
                                      roll_rad=0.2, seed=3)
    est = estimate(t, gyro, accel, FilterParams())
    rest = (est.status & Status.AT_REST) > 0
    assert rest[t > 2.5].all()  # rest detected once the means settle and rest_min_duration_s has passed
    np.testing.assert_allclose(est.final_state.gyro_bias_rad_s, (b, -b, 0.5 * b), rtol=0.03)
    assert tilt_deg(est, q)[t > 20].max() < 0.05
    plain = estimate(t, gyro, accel, FilterParams(plain=True, tau_s=2.0))
    assert tilt_deg(plain, q)[t > 20].mean() == pytest.approx(math.degrees(2.0 * b * math.sqrt(2)), rel=0.05)


def test_bias_estimate_is_bounded():
    t, gyro, accel, _ = static_record(20.0, 200.0, gyro_bias=(math.radians(5.0), 0.0, 0.0))
    est = estimate(t, gyro, accel, FilterParams(bias_limit_rad_s=math.radians(2.0)))
    assert np.all(np.abs(est.gyro_bias_rad_s) <= math.radians(2.0) + 1e-15)


@pytest.fixture(scope="module", params=[15.0, 30.0, 60.0], ids=lambda b: f"bank{b:.0f}")
def turn(request):
    bank = request.param
    return bank, coordinated_turn(math.radians(bank), 50.0, 200.0, hold_s=40.0, noise=True, seed=int(bank))


def test_airspeed_aiding_holds_tilt_through_a_sustained_turn(turn):
    bank, (t, gyro, accel, q, airspeed, _vel) = turn
    err = tilt_deg(estimate(t, gyro, accel, FilterParams(), airspeed_m_s=airspeed), q)
    assert metrics.rmse(err) < 0.2 and err.max() < 0.5  # measured 0.08 / 0.25 at every bank
    plain = tilt_deg(estimate(t, gyro, accel, FilterParams(plain=True, tau_s=2.0)), q)
    assert plain.max() > 0.8 * bank  # the paper's problem: the plain filter follows the apparent vertical


def test_a_pitot_at_a_standstill_does_not_aid():
    """An aircraft waiting on the runway, its pitot reading 0.4 m/s of noise at 10 Hz: differentiated, that is
    several m/s^2 of 'acceleration' (tens of degrees in the specific force's direction), so below
    ``COURSE_MIN_SPEED_M_S`` the airspeed compensates nothing and the tilt stays the accelerometer's. Measured
    on the JSBSim c172x waiting 5 s before its take-off roll: 2.4 deg of tilt error at rest with GNSS and 7.8
    without, before the rule; 0.3 after. Here: 0.017 deg after the first second, as without the pitot (2.79
    before)."""
    t, gyro, accel, q = static_record(20.0, 200.0, accel_vrw=ICM_VRW, gyro_arw=ICM_ARW, pitch_rad=0.2, seed=5)
    airspeed = np.full(len(t), np.nan)
    airspeed[::20] = np.random.default_rng(6).normal(0.0, 0.4, len(t[::20]))
    err = tilt_deg(estimate(t, gyro, accel, FilterParams(), airspeed_m_s=airspeed), q)
    still = tilt_deg(estimate(t, gyro, accel, FilterParams()), q)
    assert err[t > 1.0].max() < 0.2 and err.max() <= still.max() + 0.05
    noisy = np.where(np.isfinite(airspeed), airspeed + 30.0, np.nan)  # the same noise in flight is used
    flying = estimate(t, gyro, accel, FilterParams(), airspeed_m_s=noisy)
    assert ((flying.status & Status.AIDED_AIRSPEED) > 0)[t > 1.0].all()


@pytest.mark.parametrize("heading_deg", [0.0, 100.0])
def test_gps_velocity_aiding_at_5_hz(turn, heading_deg):
    """The filter's yaw starts at 0: the vehicle's real heading (here 0 or 100 degrees) must not matter."""
    from gyrovert.estimator import quaternion

    bank, (t, gyro, accel, q, _airspeed, vel) = turn
    rng = np.random.default_rng(9)
    noisy = vel + rng.standard_normal(vel.shape) * 0.1  # 0.1 m/s GPS velocity noise
    gps = np.where((np.arange(len(t)) % 40 == 0)[:, None], noisy, np.nan)  # 5 Hz
    qz = np.array(quaternion.from_euler(0.0, 0.0, math.radians(heading_deg)))
    q = quaternion.multiply_array(qz, q)
    gps = quaternion.rotate_array(np.broadcast_to(qz, (len(t), 4)), gps)
    est = estimate(t, gyro, accel, FilterParams(), vel_ned_m_s=gps)
    err = tilt_deg(est, q)
    assert (est.status & Status.AIDED_VELOCITY).mean() > 0.99
    # measured 0.73/1.02, 0.60/0.97, 0.50/1.10 (bank 15, 30, 60), the same at either heading
    assert metrics.rmse(err) < 1.0 and err[t > 5].max() < 1.6
    plain = tilt_deg(estimate(t, gyro, accel, FilterParams(plain=True, tau_s=2.0)), q)
    assert metrics.rmse(err) < 0.15 * metrics.rmse(plain)


def test_unaided_steady_turn_takes_the_vertical_from_the_rotation_axis():
    """Unaided, in a steady coordinated turn the rotation axis is the vertical and the accelerometer's norm and
    direction confirm it: measured 3.6, 2.9 and 2.1 deg RMSE at 15, 30 and 60 degrees of bank, against 12.1,
    8.7 and 4.4 without it (the error left is the roll-in and roll-out, before the turn is steady for a
    second). At 15 degrees the turn's 3 deg/s is steady only within the gyro noise measured at rest."""
    for bank, limit in ((15.0, 0.4), (30.0, 0.45), (60.0, 0.6)):
        t, gyro, accel, q, _, _ = coordinated_turn(math.radians(bank), 50.0, 200.0, hold_s=40.0, noise=True,
                                                   seed=int(bank))
        est = estimate(t, gyro, accel, FilterParams())
        without = estimate(t, gyro, accel, FilterParams(turn_vertical=False))
        assert (est.status & Status.STEADY_TURN).any()
        assert metrics.rmse(tilt_deg(est, q)) < limit * metrics.rmse(tilt_deg(without, q))
        in_turn = (t > 25.0) & (t < 50.0)  # steady for a while: the vertical is the rotation axis
        assert np.median(tilt_deg(est, q)[in_turn]) < 1.0  # measured 0.51, 0.52, 0.33


def test_gate_closes_in_a_steep_unaided_turn_and_holds_it_on_the_gyro():
    """Without the steady-turn vertical, the gate alone: closed through the whole 60-degree turn (no timer
    forces it open), the tilt held on the gyro. Measured 4.4 deg RMSE (the roll-in before the gate closes)
    against the plain filter's 42.9."""
    t, gyro, accel, q, _, _ = coordinated_turn(math.radians(60.0), 50.0, 200.0, hold_s=40.0, noise=True, seed=60)
    est = estimate(t, gyro, accel, FilterParams(turn_vertical=False))
    plain = estimate(t, gyro, accel, FilterParams(plain=True, tau_s=2.0))
    in_turn = (t > 13.0) & (t < 53.0)
    assert est.gated[in_turn].mean() > 0.99
    assert metrics.rmse(tilt_deg(est, q)) < 0.2 * metrics.rmse(tilt_deg(plain, q))
    err = tilt_deg(est, q)
    # level again (roll-out ends at t = 56 s): the gate reopens and the tilt is back under 1 degree within
    # 10 s (measured 0.04 deg after 65 s)
    assert err[t > 65.0].max() < 1.0


def test_recovery_rule_ends_the_gyro_only_time_when_the_acceleration_ends():
    """A 30-s forward acceleration of 0.4 g without rotation (a catapult, a sled): unaided it looks like a
    22-degree pitch-up; the gate holds the attitude on the gyro for as long as it lasts, and the recovery rule
    (the specific force near g for a window) reopens it when it is over. Measured: gated 1.9 s after the
    onset with 6.5 deg of error, gated throughout after that, reopened 2.3 s after the end, 0.04 deg after."""
    rate = 200.0
    n = int(60 * rate)
    t = np.arange(n) / rate
    accel = specific_force_frd(np.tile([1.0, 0, 0, 0], (n, 1)), (0.4 * G, 0.0, 0.0))
    accel[: int(10 * rate)] = (0.0, 0.0, -G)
    accel[int(40 * rate):] = (0.0, 0.0, -G)
    est = estimate(t, np.zeros((n, 3)), accel, FilterParams())
    err = np.degrees(metrics.inclination_error_rad(est.q, np.tile([1.0, 0, 0, 0], (n, 1))))
    assert est.gated[(t > 13.0) & (t < 40.0)].all()
    assert err[(t > 10.0) & (t < 40.0)].max() < 8.0  # the onset, before the gate closes; 22 deg ungated
    recovery_t = t[(est.status & Status.RECOVERY) > 0]
    assert recovery_t.size and 40.0 < recovery_t[0] < 44.0
    assert not est.gated[t > 45.0].any()
    assert err[t > 45.0].max() < 0.1


def _spun_by_hand(scale_error: float):
    """60 s of a spin at 400 deg/s about a body axis 45 deg off the vertical, with a hand's 4 m/s^2 of
    translation (1.5 and 1.1 Hz), between rests; the gyro reads ``1 + scale_error`` times the rate."""
    axis = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)
    segments = [(20.0, 0.0, 0.0, 0.0), (60.0, *(math.radians(400.0) * axis)), (10.0, 0.0, 0.0, 0.0)]
    t, gyro, _, q = piecewise_rate_motion(segments, 200.0, seed=1)
    moving = (t > 20.0) & (t < 80.0)
    accel_ned = np.zeros((len(t), 3))
    accel_ned[moving, 0] = 4.0 * np.sin(2.0 * math.pi * 1.5 * t[moving])
    accel_ned[moving, 1] = 4.0 * np.cos(2.0 * math.pi * 1.1 * t[moving])
    return t, gyro * (1.0 + scale_error), specific_force_frd(q, accel_ned), q, moving


@pytest.mark.parametrize("scale_error", [0.01, -0.01])
def test_gate_allows_the_gyro_scale_error_at_a_hands_rates(scale_error):
    """1 % of 400 deg/s is 4 deg/s of gyro error (2.8 of it tilting): more than the bias bound of 2 deg/s the gate
    used to allow, so it closed 3 s into the spin and, the hand never still, stayed closed while the tilt
    followed the gyro (measured 67 deg RMSE). The scale error's share of the rate is allowed now: measured
    3.2 deg RMSE, never gated (the rest is the complementary filter's lag behind a ramp, rate times tau)."""
    t, gyro, accel, q, moving = _spun_by_hand(scale_error)
    est = estimate(t, gyro, accel, FilterParams())
    assert not est.gated[moving].any()
    assert metrics.rmse(tilt_deg(est, q)[moving]) < 4.0
    # a gyro 2 % off: with imu_scale_error saying so, measured 6.4 deg, never gated; with the default 1 % the gate
    # closes, and the recovery rule reopens it once the gyro's predicted error (1 % of the rate, integrated)
    # passes the low-pass's (from its norm error): 6.7 deg, gated 18 % of the spin (57 deg before that rule)
    t, gyro, accel, q, moving = _spun_by_hand(2.0 * scale_error)
    assert metrics.rmse(tilt_deg(estimate(t, gyro, accel, FilterParams(imu_scale_error=0.02)), q)[moving]) < 8.0
    est = estimate(t, gyro, accel, FilterParams())
    assert metrics.rmse(tilt_deg(est, q)[moving]) < 8.0
    assert (est.status[moving] & Status.RECOVERY).any()


def test_gate_can_be_switched_off():
    t, gyro, accel, q, _, _ = coordinated_turn(math.radians(60.0), 50.0, 200.0, hold_s=20.0)
    assert not estimate(t, gyro, accel, FilterParams(gate_enabled=False)).gated.any()


def test_offline_equals_online_on_exact_sensors_and_improves_noisy_ones():
    t, gyro, accel, q, airspeed, _ = coordinated_turn(math.radians(30.0), 50.0, 200.0, hold_s=10.0)
    from gyrovert.estimator import estimate_offline

    off = estimate_offline(t, gyro, accel, FilterParams(), airspeed_m_s=airspeed)
    on_exact = tilt_deg(estimate(t, gyro, accel, FilterParams(), airspeed_m_s=airspeed), q)
    assert tilt_deg(off, q).max() < max(0.05, 1.2 * on_exact.max())  # negated airspeed keeps the physics right
    rng = np.random.default_rng(4)
    noisy_gyro = gyro + rng.standard_normal(gyro.shape) * 0.01
    noisy_accel = accel + rng.standard_normal(accel.shape) * 0.3
    on = tilt_deg(estimate(t, noisy_gyro, noisy_accel, FilterParams(), airspeed_m_s=airspeed), q)
    off = tilt_deg(estimate_offline(t, noisy_gyro, noisy_accel, FilterParams(), airspeed_m_s=airspeed), q)
    assert metrics.rmse(off) < 0.9 * metrics.rmse(on)


def test_unaided_offline_is_the_zero_phase_form_and_stays_stable_through_jitter_and_gaps():
    """Unaided, the offline estimate low-passes the specific force forwards and backwards (theory sec. 8). On
    the SWING motion with 40 % timestamp jitter, noise, two gaps and a repeated timestamp it stays finite and is
    better than the online estimate and than the two passes' mean. (A difference-equation low-pass with each
    step's coefficients, the first form tried, diverged to 150 deg on the suite's jittered flights.)"""
    from gyrovert.estimator import batch, estimate_offline

    t, gyro, accel, q = piecewise_rate_motion(SWING * 3, 250.0, jitter=0.4, seed=31)
    rng = np.random.default_rng(32)
    gyro = gyro + 0.002 + rng.standard_normal(gyro.shape) * 0.01
    accel = accel + rng.standard_normal(accel.shape) * 0.5
    t = t.copy()
    t[1500:] += 0.3  # a gap under max_gap_s: integrated
    t[3000:] += 2.0  # one over it: the low-pass restarts
    t[4000] = t[3999]
    on = estimate(t, gyro, accel)
    off = estimate_offline(t, gyro, accel)
    assert np.isfinite(off.q).all()
    fwd, bwd = on, _backward_pass(t, gyro, accel, on)
    u_f = batch._up_in_body(fwd.q)
    two_pass_mean = batch._tilted(fwd.q, u_f, batch._mean_up(u_f, bwd))
    e_on, e_off = metrics.rmse(tilt_deg(on, q)), metrics.rmse(tilt_deg(off, q))
    e_mean = metrics.rmse(np.degrees(metrics.inclination_error_rad(two_pass_mean, q)))
    # measured: online 1.91 deg, the two passes' mean 1.31, the zero-phase form 1.26
    assert e_off < e_mean < 0.75 * e_on
    assert e_off < 0.7 * e_on


def _backward_pass(t, gyro, accel, fwd):
    from gyrovert.estimator import batch

    t_back = t[-1] - t[::-1]
    gyro_back = -np.concatenate([gyro[-1:], gyro[:0:-1]], axis=0)
    return estimate(t_back, gyro_back, accel[::-1], initial_state=batch._time_reversed(fwd.final_state, t_back[0]))


def test_slow_smooth_rotation_is_not_rest():
    """Settling by 2 degrees over 3 s passes the steadiness tests, but it is motion: no bias may be learnt."""
    rate = 400.0
    n = int(20 * rate)
    t = np.arange(n) / rate
    pitch = np.radians(2.0) * np.clip(t / 3.0, 0.0, 1.0)
    from gyrovert.estimator import quaternion

    q = quaternion.from_euler_array(np.zeros(n), pitch, np.zeros(n))
    gyro = np.column_stack([np.zeros(n), np.gradient(pitch, t), np.zeros(n)])
    rng = np.random.default_rng(2)
    accel = specific_force_frd(q) + rng.standard_normal((n, 3)) * ICM_VRW * math.sqrt(rate)
    gyro = gyro + rng.standard_normal((n, 3)) * ICM_ARW * math.sqrt(rate)
    est = estimate(t, gyro, accel, FilterParams())
    assert not ((est.status & Status.AT_REST) > 0)[t < 3.0].any()
    assert np.all(np.abs(est.gyro_bias_rad_s) < math.radians(0.02))  # the 0.67 deg/s rotation was not learnt
    assert tilt_deg(est, q)[t > 5].max() < 0.1
