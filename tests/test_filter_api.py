"""The estimator's contract: batch equals streaming, state round-trips, bad input never hurts."""

import math

import numpy as np
import pytest

from gyrovert.estimator import ComplementaryFilter, FilterParams, FilterState, Status, estimate, quaternion
from gyrovert.estimator.complementary import replace_memory, state_memory
from tests.support.synth import SWING, piecewise_rate_motion, static_record


@pytest.fixture(scope="module")
def noisy_motion():
    t, gyro, accel, q = piecewise_rate_motion(SWING * 2, 250.0, jitter=0.4, seed=11)
    rng = np.random.default_rng(12)
    return t, gyro + rng.standard_normal(gyro.shape) * 0.01, accel + rng.standard_normal(accel.shape) * 0.2, q


def _stream(f, t, gyro, accel):
    atts = [f.update(t[i], gyro[i], accel[i]) for i in range(len(t))]
    return np.array([a.q for a in atts]), atts


MODES = {
    "plain": FilterParams(tau_s=0.7, plain=True, initial_gyro_bias_rad_s=(0.001, -0.002, 0.0005)),
    "gated": FilterParams(initial_gyro_bias_rad_s=(0.001, -0.002, 0.0005)),
}


@pytest.mark.parametrize("mode", sorted(MODES))
def test_batch_equals_streaming(noisy_motion, mode):
    t, gyro, accel, _ = noisy_motion
    params = MODES[mode]
    n = len(t)
    airspeed = np.where(np.arange(n) % 25 == 0, 30.0 + np.arange(n) * 1e-3, np.nan)
    vel = np.where(((np.arange(n) % 50 == 0) & (np.arange(n) < n // 2))[:, None], [[30.0, 1.0, -0.5]], np.nan)
    f = ComplementaryFilter(params)
    atts = [f.update(t[i], gyro[i], accel[i], airspeed_m_s=None if np.isnan(airspeed[i]) else airspeed[i],
                     vel_ned_m_s=None if np.isnan(vel[i, 0]) else vel[i]) for i in range(n)]
    q_stream = np.array([a.q for a in atts])
    est = estimate(t, gyro, accel, params, airspeed_m_s=airspeed, vel_ned_m_s=vel)
    np.testing.assert_allclose(est.q, q_stream, rtol=0, atol=1e-12)
    np.testing.assert_allclose(est.roll_rad, [a.roll_rad for a in atts], rtol=0, atol=1e-12)
    np.testing.assert_allclose(est.yaw_rad, [a.yaw_rad for a in atts], rtol=0, atol=1e-12)
    np.testing.assert_allclose(est.accel_weight, [a.diagnostics.accel_weight for a in atts], atol=1e-12)
    np.testing.assert_allclose(est.tau_s, [a.diagnostics.tau_s for a in atts], atol=1e-12)
    assert list(est.status) == [a.diagnostics.status for a in atts]
    if mode == "gated":
        assert np.any(est.status & Status.AIDED_VELOCITY) and np.any(est.status & Status.AIDED_AIRSPEED)


@pytest.mark.parametrize("mode", sorted(MODES))
def test_split_and_resume_equals_one_run(noisy_motion, mode):
    t, gyro, accel, _ = noisy_motion
    params = MODES[mode]
    full = estimate(t, gyro, accel, params)
    k = len(t) // 3
    first = estimate(t[:k], gyro[:k], accel[:k], params)
    second = estimate(t[k:], gyro[k:], accel[k:], params, initial_state=first.final_state)
    np.testing.assert_array_equal(np.vstack([first.q, second.q]), full.q)
    f = ComplementaryFilter(params)
    for i in range(k):
        f.update(t[i], gyro[i], accel[i])
    saved = f.state
    g = ComplementaryFilter(params)
    g.state = saved
    assert g.update(t[k], gyro[k], accel[k]).q == tuple(full.q[k])


@pytest.mark.parametrize("mode", sorted(MODES))
def test_output_is_unit_quaternion_and_tilt_ignores_heading(noisy_motion, mode):
    t, gyro, accel, _ = noisy_motion
    params = MODES[mode]
    est = estimate(t, gyro, accel, params)
    np.testing.assert_allclose(np.linalg.norm(est.q, axis=1), 1.0, atol=1e-12)
    # start the same run at another heading: roll and pitch do not change
    first = estimate(t[:1], gyro[:1], accel[:1], params).final_state
    yawed = FilterState(q=quaternion.from_euler(*est.roll_rad[0:1], *est.pitch_rad[0:1], 2.0),
                        gyro_bias_rad_s=first.gyro_bias_rad_s, t_last_s=t[0], initialised=True)
    if first.memory is not None:  # rotate the gated filter's inertial frame with it: a pure heading change
        m = state_memory(first)
        qz = quaternion.from_euler(0.0, 0.0, 2.0)
        yawed = FilterState(q=yawed.q, gyro_bias_rad_s=yawed.gyro_bias_rad_s, t_last_s=t[0], initialised=True,
                            samples_used=1, resets=1, memory=first.memory)
        yawed = replace_memory(yawed, q_inertial=quaternion.multiply(*qz, *m["q_inertial"]),
                               lp=quaternion.rotate_body_to_earth(*qz, *m["lp"]))
    other = estimate(t[1:], gyro[1:], accel[1:], params, initial_state=yawed)
    np.testing.assert_allclose(other.roll_rad, est.roll_rad[1:], atol=1e-9)
    np.testing.assert_allclose(other.pitch_rad, est.pitch_rad[1:], atol=1e-9)


def test_non_finite_input_never_gives_non_finite_output(noisy_motion):
    t, gyro, accel, _ = noisy_motion
    rng = np.random.default_rng(5)
    t, gyro, accel = t.copy(), gyro.copy(), accel.copy()
    bad = rng.choice(len(t), 300, replace=False)
    bad[0] = 0  # including the very first sample
    for j, i in enumerate(bad):
        target = (t, gyro, accel)[j % 3]
        value = (math.nan, math.inf, -math.inf)[j % 3 - 1]
        if target.ndim == 1:
            target[i] = value
        else:
            target[i, j % 3] = value
    est = estimate(t, gyro, accel)
    assert np.all(np.isfinite(est.q)) and np.all(np.isfinite(est.roll_rad))
    assert np.all(np.isfinite(estimate(t, gyro, accel, FilterParams(plain=True)).q))
    skipped = (est.status & Status.SKIPPED_BAD_INPUT) > 0
    assert skipped.sum() == len(set(bad.tolist()))
    assert est.final_state.samples_skipped == skipped.sum()
    # garbage that is not even a number is bad input too, not an exception
    f = ComplementaryFilter()
    att = f.update("x", (0, 0, 0), (0, 0, -9.8))
    assert att.diagnostics.status & Status.SKIPPED_BAD_INPUT and all(math.isfinite(v) for v in att.q)
    att = f.update(0.0, (0, 0), None)
    assert att.diagnostics.samples_skipped == 2


def test_zero_and_negative_dt_are_skipped():
    t, gyro, accel, _ = static_record(1.0, 100.0, accel_vrw=0.01, seed=1)
    t = t.copy()
    t[50] = t[49]  # duplicate
    t[60] = t[59] - 0.005  # slightly out of order
    est = estimate(t, gyro, accel)
    assert est.status[50] & Status.SKIPPED_TIME and est.status[60] & Status.SKIPPED_TIME
    np.testing.assert_array_equal(est.q[50], est.q[49])
    assert est.final_state.samples_skipped == 2 and est.final_state.resets == 1


def test_large_gap_and_time_jump_back_reinitialise_tilt_and_keep_heading():
    params = FilterParams(tau_s=5.0, max_gap_s=0.5, hold_gap_s=1.5, plain=True)
    f = ComplementaryFilter(params)
    f.update(0.0, (0, 0, 0), (0, 0, -9.8))
    for k in range(1, 101):  # yaw at 0.5 rad/s for 1 s
        f.update(k * 0.01, (0, 0, 0.5), (0, 0, -9.8))
    yaw_before = f.update(1.01, (0, 0, 0), (0, 0, -9.8)).yaw_rad
    # 2 s of silence, then the vehicle is rolled 30 degrees: no integration across the gap
    f_roll = (0.0, 9.8 * math.sin(math.radians(-30)) * -1, -9.8 * math.cos(math.radians(30)))
    att = f.update(3.01, (5.0, 5.0, 5.0), f_roll)
    assert att.diagnostics.status & Status.RESET
    assert math.degrees(att.roll_rad) == pytest.approx(-30.0, abs=1e-9)
    assert att.yaw_rad == pytest.approx(yaw_before, abs=1e-12)
    # an autopilot reboot: time restarts near zero
    att = f.update(0.02, (0, 0, 0), (0, 0, -9.8))
    assert att.diagnostics.status & Status.RESET and att.diagnostics.resets == 3
    att = f.update(0.03, (0, 0, 0), (0, 0, -9.8))
    assert att.diagnostics.status == Status.INITIALISED | Status.ACCEL_USED


@pytest.mark.parametrize("plain", [True, False])
def test_free_fall_is_a_gyro_only_step(plain):
    f = ComplementaryFilter(tau_s=0.1, plain=plain)
    f.update(0.0, (0, 0, 0), (0, 0, -9.8))
    att = f.update(0.01, (1.0, 0, 0), (0.0, 0.01, 0.0))
    assert att.diagnostics.status & Status.ACCEL_UNUSABLE
    assert att.roll_rad == pytest.approx(0.01, abs=1e-12)


def test_reset_forgets_everything():
    f = ComplementaryFilter(tau_s=1.0)
    f.update(0.0, (0, 0, 0), (0, -5, -8))
    f.reset()
    assert f.state == ComplementaryFilter(tau_s=1.0).state


@pytest.mark.parametrize("kwargs, word", [
    ({"tau_s": 0.0}, "tau_s"),
    ({"tau_s": float("nan")}, "tau_s"),
    ({"gyro_arw_rad_sqrt_s": 1e-3}, "both"),
    ({"gyro_arw_rad_sqrt_s": -1.0, "accel_vrw_m_s_sqrt_s": 1e-3}, "gyro_arw_rad_sqrt_s"),
    ({"max_gap_s": -1}, "max_gap_s"),
    ({"initial_gyro_bias_rad_s": (0, 0)}, "initial_gyro_bias_rad_s"),
    ({"min_accel_norm_m_s2": -1}, "min_accel_norm_m_s2"),
])
def test_bad_parameters_raise_value_error_naming_them(kwargs, word):
    with pytest.raises(ValueError, match=word):
        FilterParams(**kwargs)


def test_tau_from_noise_figures_by_eq7():
    from gyrovert.estimator import tuning

    arw = tuning.arw_from_deg_s_per_sqrt_hz(2.8e-3)  # ICM-42688: 2.8 mdps/sqrt(Hz)
    vrw = tuning.vrw_from_ug_per_sqrt_hz(70.0)  # 70 ug/sqrt(Hz)
    p = FilterParams(gyro_arw_rad_sqrt_s=arw, accel_vrw_m_s_sqrt_s=vrw)
    assert p.resolved_tau_s == pytest.approx(70e-6 / math.radians(2.8e-3), rel=1e-12)
    assert FilterParams(tau_s=3.0, gyro_arw_rad_sqrt_s=arw, accel_vrw_m_s_sqrt_s=vrw).resolved_tau_s == 3.0
    assert ComplementaryFilter(p).update(0, (0, 0, 0), (0, 0, -9.8)).diagnostics.predicted_tilt_sigma_rad \
        == pytest.approx(math.sqrt(vrw * arw / 9.80665))


def test_datasheet_conversions():
    from gyrovert.estimator import tuning

    assert tuning.arw_from_deg_per_sqrt_h(60.0) == pytest.approx(math.radians(1.0))
    assert tuning.arw_to_deg_per_sqrt_h(tuning.arw_from_deg_per_sqrt_h(0.34)) == pytest.approx(0.34)
    assert tuning.vrw_from_m_s_per_sqrt_h(0.6) == pytest.approx(0.01)
    assert tuning.vrw_to_ug_per_sqrt_hz(tuning.vrw_from_ug_per_sqrt_hz(100.0)) == pytest.approx(100.0)
    assert tuning.rate_from_deg_per_h(3600.0) == pytest.approx(math.radians(1.0))
    assert tuning.accel_from_mg(1000.0) == pytest.approx(9.80665)
    with pytest.raises(ValueError, match="tau_s"):
        tuning.tilt_sigma_rad(0.0, 1e-3, 1e-3)


@pytest.mark.parametrize("plain", [True, False])
def test_a_short_outage_in_a_turn(plain):
    """A 2-s gap in a 45-degree turn. Unaided, one accelerometer sample points to the apparent vertical (45
    degrees off) and its norm says so: the attitude is held. With airspeed, the specific force less omega x v is
    gravity again: the tilt is re-initialised from it, right. Forcing a plain re-initialisation (hold_gap_s =
    max_gap_s) takes the apparent vertical."""
    from gyrovert.estimator import metrics
    from tests.support.synth import coordinated_turn

    t, gyro, accel, q, airspeed, _ = coordinated_turn(math.radians(45.0), 50.0, 200.0, hold_s=20.0)
    keep = (t < 20.0) | (t > 22.0)
    kw = {"plain": True, "tau_s": 2.0} if plain else {}
    aiding = {} if plain else {"airspeed_m_s": airspeed[keep]}
    est = estimate(t[keep], gyro[keep], accel[keep], FilterParams(**kw), **aiding)
    at = np.searchsorted(t[keep], 22.0)
    err = np.degrees(metrics.inclination_error_rad(est.q, q[keep]))
    if plain:
        assert est.status[at] & Status.GAP_HELD and not est.status[at] & Status.RESET
        # the truth turned meanwhile but its tilt is the same: the held tilt is as good as before the gap
        assert abs(err[at] - err[at - 1]) < 1.0
    else:
        assert est.status[at] & Status.RESET
        assert err[at:at + 400].max() < 0.5
    reinit = estimate(t[keep], gyro[keep], accel[keep], FilterParams(hold_gap_s=0.5, **kw), **aiding)
    assert reinit.status[at] & Status.RESET
    assert np.degrees(metrics.inclination_error_rad(reinit.q[at:at + 1], q[keep][at:at + 1]))[0] > 40.0
