"""Noise identification (estimator.allan, estimator.imu_noise, estimator.stillness).

The Allan deviation, its degrees of freedom and its intervals are checked against allantools; the
slope fits on seeded simulations of a still IMU with known white noise, flicker (bias instability)
and bias random walk (tests/synth.py), with the record lengths stated in each test.
"""

import math

import allantools
import numpy as np
import pytest
from scipy import stats

from gyrovert.estimator import FilterParams, allan, estimate, stillness, tuning
from gyrovert.estimator.imu_noise import identify_imu_noise, tilt_tuning
from tests.support.synth import G, noisy_static_imu, static_record

RATE_HZ = 100.0
# An ICM-42688-class part: 2.8 mdps/sqrt(Hz) gyro noise, 5 deg/h bias instability, 150 ug/sqrt(Hz).
GYRO = dict(white=tuning.arw_from_deg_s_per_sqrt_hz(2.8e-3), bias_instability=tuning.rate_from_deg_per_h(5.0),
            random_walk=2e-7, bias=0.003)
ACCEL = dict(white=tuning.vrw_from_ug_per_sqrt_hz(150.0), bias_instability=1e-4)


def test_overlapping_adev_matches_allantools():
    rng = np.random.default_rng(11)
    y = 0.2 + rng.standard_normal(30_000) * 0.01 + np.cumsum(rng.standard_normal(30_000)) * 1e-4
    curve = allan.allan_deviation(y, 0.005)
    taus, adev, _, _ = allantools.oadev(y, rate=200.0, data_type="freq", taus=curve.tau_s)
    np.testing.assert_allclose(taus, curve.tau_s)
    np.testing.assert_allclose(curve.adev, adev, rtol=1e-9)


@pytest.mark.parametrize("alpha", [2, 1, 0, -1, -2])
def test_edf_matches_allantools(alpha):
    n = 10_001
    m = np.array([1, 2, 5, 30, 300, 2500])
    ours = allan.edf_overlapping(n, m, np.full(len(m), alpha))
    theirs = np.array([max(allantools.edf_simple(n, int(mi), alpha), 1.0) for mi in m])
    np.testing.assert_allclose(ours, theirs, rtol=1e-12)


@pytest.mark.parametrize("dof", [3.0, 10.0, 100.0, 5000.0])
def test_confidence_interval_matches_allantools(dof):
    """Wilson-Hilferty chi-squared (numpy only) against scipy's exact one, through allantools."""
    lo, hi = allantools.confidence_interval(1.0, dof, ci=allan.ONE_SIGMA_CONFIDENCE)
    p_low = (1 - allan.ONE_SIGMA_CONFIDENCE) / 2
    ours_lo = math.sqrt(dof / allan.chi2_quantile(1 - p_low, dof))
    ours_hi = math.sqrt(dof / allan.chi2_quantile(p_low, dof))
    tolerance = 0.08 if dof < 5 else 0.01  # Wilson-Hilferty is rough for very few degrees of freedom
    assert ours_lo == pytest.approx(lo, rel=tolerance)
    assert ours_hi == pytest.approx(hi, rel=tolerance)
    assert allan.chi2_quantile(0.05, dof) == pytest.approx(stats.chi2.ppf(0.05, dof), rel=max(tolerance, 0.02))


@pytest.fixture(scope="module")
def sim_noise():
    """4000 s at 100 Hz (400 000 samples per axis) of the ICM-42688-class part, seed 7."""
    t, gyro, accel, _ = noisy_static_imu(4000.0, RATE_HZ, gyro=GYRO, accel=ACCEL, seed=7)
    return identify_imu_noise(gyro, accel, 1.0 / RATE_HZ)


def test_recovers_arw_and_vrw_within_10_percent(sim_noise):
    np.testing.assert_allclose(sim_noise.figures("gyro", "white"), GYRO["white"], rtol=0.10)
    np.testing.assert_allclose(sim_noise.figures("accel", "white"), ACCEL["white"], rtol=0.10)
    for axis in (*sim_noise.gyro, *sim_noise.accel):
        assert axis.white.identified
        assert axis.white.ci_low < axis.white.value < axis.white.ci_high


def test_recovers_bias_instability_within_30_percent(sim_noise):
    """The gyro floor (0.664 B = 1.6e-5 rad/s) starts near tau = 10 s: a 4000 s record shows it."""
    np.testing.assert_allclose(sim_noise.figures("gyro", "bias_instability"), GYRO["bias_instability"], rtol=0.30)
    assert not any(a.bias_instability.upper_bound for a in sim_noise.gyro)


def test_flags_what_the_record_cannot_show(sim_noise):
    """The accelerometer floor would start near tau = 500 s, beyond the 200 s the 4000 s record can
    read with 20 clusters; the gyro's tiny random walk never rises above the floor. Both are upper
    bounds, and true upper bounds."""
    for a in sim_noise.accel:
        assert a.bias_instability.upper_bound and a.bias_instability.value > ACCEL["bias_instability"]
        assert "upper bound" in a.bias_instability.note
    for a in sim_noise.gyro:
        assert a.random_walk.upper_bound and a.random_walk.value > GYRO["random_walk"]


def test_recovers_rate_random_walk():
    """White noise plus a strong bias random walk (they cross at tau = 17 s), 2000 s at 100 Hz."""
    n_arw, k_rrw = 1e-3, 1e-4
    t, gyro, accel, _ = noisy_static_imu(2000.0, RATE_HZ, gyro=dict(white=n_arw, random_walk=k_rrw),
                                         accel=dict(white=1e-2), seed=3)
    noise = identify_imu_noise(gyro, accel, 1.0 / RATE_HZ)
    for a in noise.gyro:
        assert a.random_walk.identified
        assert a.random_walk.value == pytest.approx(k_rrw, rel=0.30)
        assert a.white.value == pytest.approx(n_arw, rel=0.10)


def test_short_record_reads_arw_but_bounds_bias_instability():
    """60 s: ARW within 10 %, but the bias instability is only an upper bound."""
    t, gyro, accel, _ = noisy_static_imu(60.0, RATE_HZ, gyro=GYRO, accel=ACCEL, seed=5)
    noise = identify_imu_noise(gyro, accel, 1.0 / RATE_HZ)
    np.testing.assert_allclose(noise.figures("gyro", "white"), GYRO["white"], rtol=0.10)
    for a in noise.gyro:
        assert a.bias_instability.upper_bound
        assert a.bias_instability.value >= GYRO["bias_instability"]


def test_recommended_tau_reaches_eq6_minimum():
    """Tune on a 600 s white-noise record, then run the filter with the recommended tau on another
    (1500 s, 100 Hz): the RMS tilt error is within 10 % of eq. (6)'s minimum sqrt(V N / g)."""
    arw, vrw = 2e-4, 4e-3  # tau* = 2.04 s
    _, gyro, accel, _ = static_record(600.0, RATE_HZ, accel_vrw=vrw, gyro_arw=arw, seed=21)
    tune = tilt_tuning(identify_imu_noise(gyro, accel, 1.0 / RATE_HZ))
    assert tune.tau_s == pytest.approx(tuning.optimal_tau_s(vrw, arw), rel=0.10)
    assert tune.sigma_tilt_rad == pytest.approx(tuning.min_tilt_sigma_rad(vrw, arw), rel=0.10)
    t, gyro, accel, _ = static_record(1500.0, RATE_HZ, accel_vrw=vrw, gyro_arw=arw, seed=22)
    est = estimate(t, gyro, accel, FilterParams(tau_s=tune.tau_s, plain=True))
    settled = t > 10 * tune.tau_s
    rms = float(np.sqrt(np.mean(np.concatenate([est.roll_rad[settled], est.pitch_rad[settled]]) ** 2)))
    assert rms == pytest.approx(tuning.min_tilt_sigma_rad(vrw, arw), rel=0.10)


def test_bias_instability_tilt_error_is_eq5(sim_noise):
    tune = tilt_tuning(sim_noise)
    assert tune.bias_instability_tilt_error_rad == pytest.approx(tune.tau_s * tune.gyro_bias_instability_rad_s)
    assert tune.gyro_bias_rad_s == pytest.approx((GYRO["bias"],) * 3, abs=1e-4)


def _rest_move_rest(seed=4):
    """20 s still, 15 s of handling (rotation and shaking), 40 s still at a new tilt; 200 Hz."""
    rate = 200.0
    rng = np.random.default_rng(seed)
    t1, g1, a1, _ = static_record(20.0, rate, accel_vrw=2e-3, gyro_arw=1e-4, seed=seed)
    n_move = int(15 * rate)
    tm = np.arange(n_move) / rate
    g2 = np.column_stack([0.8 * np.sin(2 * np.pi * 0.7 * tm), 0.5 * np.cos(2 * np.pi * 0.4 * tm), 0.3 * tm / 15])
    g2 += rng.standard_normal((n_move, 3)) * 1e-4 * math.sqrt(rate)
    a2 = np.array([0.0, 0.0, -G]) + rng.standard_normal((n_move, 3)) * 1.5
    t3, g3, a3, _ = static_record(40.0, rate, accel_vrw=2e-3, gyro_arw=1e-4, roll_rad=0.2, seed=seed + 1)
    gyro = np.vstack([g1, g2, g3])
    accel = np.vstack([a1, a2, a3])
    return np.arange(len(gyro)) / rate, gyro, accel


def test_still_segment_is_the_longest_rest():
    t, gyro, accel = _rest_move_rest()
    seg = stillness.longest_still_segment(t, gyro, accel)
    assert seg is not None
    assert 35.0 <= seg.start_t_s <= 37.5  # the move ends at 35 s; one settling window is dropped
    assert seg.end_t_s == pytest.approx(t[-1])
    assert stillness.quiet_fraction(t[:7000], gyro[:7000], accel[:7000]) < 0.8


def test_clipping_detected_only_at_a_range_limit():
    rng = np.random.default_rng(2)
    accel = np.array([0.0, 0.0, -G]) + rng.standard_normal((5000, 3)) * 8.0
    np.testing.assert_array_equal(stillness.clipped_samples(accel), [0, 0, 0])
    clipped = np.clip(accel, -2 * G, 2 * G)
    counts = stillness.clipped_samples(clipped)
    assert counts[2] > 0 and counts[2] == np.count_nonzero(np.abs(clipped[:, 2]) == 2 * G)
    quantised = np.round(np.array([0.0, 0.0, -G]) + rng.standard_normal((5000, 3)) * 0.02, 2)
    np.testing.assert_array_equal(stillness.clipped_samples(quantised), [0, 0, 0])


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError, match="at least 8 samples"):
        allan.allan_deviation(np.zeros(5), 0.01)
    with pytest.raises(ValueError, match="finite"):
        allan.allan_deviation(np.array([0.0, np.nan] * 10), 0.01)
    with pytest.raises(ValueError, match="sample_period_s"):
        allan.allan_deviation(np.zeros(100), 0.0)
