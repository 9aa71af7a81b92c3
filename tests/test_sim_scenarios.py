"""Every scenario, short (40 s simulated), as a regression test: each estimator's tilt error must stay
within the thresholds measured on this bench (ICM-42688 preset, 400 Hz, seed 1), and each manoeuvre
must still be the manoeuvre it claims (it loads the accelerometer as it should)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrovert.sim.bench.run import run_bench
from gyrovert.sim.flight.scenarios import SCENARIOS

# (tilt RMSE over the run, tilt max over the run) in degrees, measured with jsbsim 1.3.3, vqf 2.1.2,
# imufusion 1.3.3, gyrovert's gated filter (default FilterParams, unaided and aided by the bench's
# airspeed and GPS velocity) and the plain filter (plain=True), as merged from main at 9715e73..8b95b12.
# gyrovert may only get better; a reference that gets worse means the bench changed. Exception, on purpose:
# unaided turn60 went from 26.44 to 32.58 here when the steady-turn vertical came in (it halves the 15- and
# 30-degree turns of the full-length suite and brings the full turn60 from 24.2 to 23.4). And aided turn15
# went from 0.41/0.7 to 0.65/1.36 with the velocity observer: this bench's GNSS has no latency, the observer's
# prior is 0.1 +- 0.1 s and takes the roll-out to learn it (the suite, 50-200 ms late, went from 1.75 to 0.48).
MEASURED = {
    "turn15": {"gyrovert": (12.13, 16.3), "gyrovert_aided": (0.65, 1.36), "plain": (11.47, 15.2), "vqf": (11.42, 15.5), "fusion": (11.47, 15.2), "accel_only": (12.01, 16.4)},  # noqa: E501
    "turn30": {"gyrovert": (24.95, 31.4), "gyrovert_aided": (0.42, 0.9), "plain": (22.56, 29.7), "vqf": (22.95, 30.8), "fusion": (22.25, 29.7), "accel_only": (23.84, 32.4)},  # noqa: E501
    "turn60": {"gyrovert": (32.58, 47.0), "gyrovert_aided": (0.66, 1.1), "plain": (42.19, 55.2), "vqf": (45.22, 57.9), "fusion": (36.91, 54.8), "accel_only": (47.63, 64.5)},  # noqa: E501
    "pullup": {"gyrovert": (3.88, 6.0), "gyrovert_aided": (0.56, 0.9), "plain": (29.97, 67.5), "vqf": (37.35, 99.1), "fusion": (29.45, 58.7), "accel_only": (33.47, 72.0)},  # noqa: E501
    "accel": {"gyrovert": (17.00, 23.9), "gyrovert_aided": (0.56, 1.0), "plain": (23.04, 36.7), "vqf": (24.09, 39.1), "fusion": (19.68, 33.1), "accel_only": (26.37, 39.7)},  # noqa: E501
    "takeoff": {"gyrovert": (6.12, 8.6), "gyrovert_aided": (1.74, 3.1), "plain": (5.99, 8.5), "vqf": (5.38, 8.1), "fusion": (5.99, 8.5), "accel_only": (6.22, 9.0)},  # noqa: E501
    "rollrev": {"gyrovert": (29.11, 45.3), "gyrovert_aided": (0.68, 1.2), "plain": (23.79, 50.3), "vqf": (32.99, 54.7), "fusion": (17.74, 47.9), "accel_only": (47.14, 142.2)},  # noqa: E501
    "turbulence": {"gyrovert": (1.51, 2.8), "gyrovert_aided": (0.66, 0.8), "plain": (2.00, 3.8), "vqf": (1.87, 3.3), "fusion": (1.95, 3.8), "accel_only": (4.22, 15.9)},  # noqa: E501
}

_cache: dict[str, object] = {}


def _run(name):
    if name not in _cache:
        _cache[name] = run_bench(name, duration_s=max(40.0, SCENARIOS[name].min_duration_s), seed=1)
    return _cache[name]


def test_every_scenario_has_a_regression_entry():
    assert set(MEASURED) == set(SCENARIOS)


def _scores_of(res, est: str) -> dict:
    """The scores of ``est``; the optional references (VQF, Fusion) skip this one pair when missing."""
    if est in res.unavailable and est in ("vqf", "fusion"):
        pytest.skip(f"{est} is not installed here ({res.unavailable[est]}): pip install -e '.[test]'")
    assert est in res.scores, f"{est} did not run: {res.unavailable.get(est)}"
    return res.scores[est]


@pytest.mark.parametrize("name,est", [(n, e) for n in SCENARIOS for e in MEASURED[n]])
def test_scenario_scores_stay_within_the_measured_thresholds(name, est):
    res = _run(name)
    rmse, mx = MEASURED[name][est]
    s = _scores_of(res, est)
    assert s["tilt_rmse_run_deg"] <= 1.15 * rmse + 0.3, f"{name} {est}: RMSE {s['tilt_rmse_run_deg']:.2f}"
    assert s["tilt_max_run_deg"] <= 1.15 * mx + 0.5, f"{name} {est}: max {s['tilt_max_run_deg']:.2f}"
    for key in ("roll_rmse_run_deg", "pitch_rmse_run_deg", "tilt_rmse_manoeuvre_deg"):
        assert math.isfinite(s[key])


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_the_accelerometer_bias_floor_is_a_calibrated_consumer_part(name):
    assert 0.0 < _run(name).bias_floor_deg < 0.5  # a few mg


def _man(res):
    t = res.imu.t_s
    a, b = res.window_s
    return (t >= a) & (t <= b)


@pytest.mark.parametrize("name,bank_deg", [("turn15", 15), ("turn30", 30), ("turn60", 60)])
def test_turns_fool_the_accelerometer_by_the_bank_angle(name, bank_deg):
    res = _run(name)
    n = np.linalg.norm(res.flight.specific_force_m_s2, axis=1) / 9.80665
    assert n.max() >= 1 / math.cos(math.radians(bank_deg)) - 0.03
    # coordinated: the accelerometer alone reads roughly wings level, off by the whole bank
    assert res.scores["accel_only"]["tilt_rmse_manoeuvre_deg"] > 0.8 * bank_deg


def test_manoeuvre_geometry():
    nf = {k: np.linalg.norm(_run(k).flight.specific_force_m_s2, axis=1) / 9.80665 for k in ("pullup", "rollrev")}
    assert nf["pullup"].max() > 4.0  # the f16 pull-up is a 4-6 g one
    roll = np.degrees(_run("rollrev").flight.euler_rad[:, 0])
    assert roll.max() > 70 and roll.min() < -70
    takeoff = _run("takeoff").flight
    assert takeoff.airspeed_m_s[0] < 1.0 and takeoff.altitude_m.max() - takeoff.altitude_m[0] > 5.0  # airborne
    accel = _run("accel").flight
    assert accel.airspeed_m_s.max() - accel.airspeed_m_s[0] > 30.0  # full power really accelerates
    assert _run("turbulence").scores["accel_only"]["tilt_max_manoeuvre_deg"] > 5.0


@pytest.mark.parametrize("est", ["gyrovert", "vqf", "fusion"])
def test_steady_flight_before_the_manoeuvre_is_scored_low(est):
    """Before the manoeuvre every estimator sits near the accelerometer-bias floor (after the warm-up)."""
    from gyrovert.estimator import metrics

    res = _run("turn30")
    _scores_of(res, est)
    t = res.imu.t_s
    m = (t > 5.0) & (t < res.window_s[0])
    err = np.degrees(metrics.inclination_error_rad(res.quaternions[est][m], res.q_true[m]))
    assert metrics.rmse(err) < 1.5, est
