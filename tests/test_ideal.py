"""The ideal filter of a suite run (sim/bench/ideal.py): exact with exact data, blind to an accelerometer bias in
level flight (it looks like a tilt), and it sees the bias once the heading turns; the benchmark's plumbing on a
real JSBSim run (its errors come out of the run's own streams)."""

import math

import numpy as np
import pytest

from gyrovert.estimator.quaternion import conjugate_array, from_euler_array, rotate_array
from gyrovert.sim.bench.ideal import GROUPS, ideal_tilt_error_deg
from gyrovert.sim.sensors.imu_model import preset

G = 9.80665
RATE_HZ = 100.0
MODEL = preset("bmi088")


def _turning(duration_s: float, turn_rate_deg_s: float, speed_m_s: float = 40.0):
    """Level flight at constant speed turning at a constant rate, coordinated: (t, q, body rate, specific force)."""
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    r = math.radians(turn_rate_deg_s)
    phi = math.atan2(speed_m_s * r, G)
    q = from_euler_array(np.full_like(t, phi), np.zeros_like(t), r * t)
    q_inv = conjugate_array(q)
    w = rotate_array(q_inv, np.tile([0.0, 0.0, r], (len(t), 1)))
    f = np.tile([0.0, 0.0, -math.hypot(G, speed_m_s * r)], (len(t), 1))
    return t, q, w, f


def _ideal(flight, accel_error, fix_every_s: float = 0.2, groups=GROUPS):
    t, q, w, f = flight
    fixes = np.arange(0.1, t[-1], fix_every_s)
    return ideal_tilt_error_deg(t, q, w, f, np.zeros_like(w), np.broadcast_to(accel_error, w.shape), fixes,
                                np.zeros((len(fixes), 3)), 0.1, MODEL, groups)


def test_exact_samples_and_fixes_leave_no_error():
    err = _ideal(_turning(30.0, 5.0), np.zeros(3))
    assert np.abs(err).max() < 1e-9


def test_an_accelerometer_bias_in_level_flight_is_a_tilt_nobody_can_see():
    """Straight and level, a horizontal bias ``b`` and a tilt ``b / g`` give the same velocities: the ideal
    filter, with a 5-deg tilt prior and the preset's 3-mg bias prior, puts nearly all of it in its tilt."""
    bias = np.array([0.03, -0.02, 0.0])
    err = _ideal(_turning(60.0, 0.0), bias)
    floor = math.degrees(math.hypot(*bias[:2]) / G)
    assert err[-1] == pytest.approx(floor, rel=0.1)


def test_a_full_turn_shows_the_bias_and_frees_the_tilt():
    """Turning, the bias turns with the body and a tilt does not: after a 360-deg turn the fixes tell them apart,
    unless the filter has no state for the bias. (With every group as a state the gyro's errors, which a steady
    turn also rotates, share the blame: 0.09 of the 0.21 deg stay.)"""
    bias = np.array([0.03, -0.02, 0.0])
    floor = math.degrees(math.hypot(*bias[:2]) / G)
    turn = _turning(60.0, 6.0)
    with_state = _ideal(turn, bias, groups=("accel_bias",))
    without = _ideal(turn, bias, groups=())
    every = _ideal(turn, bias)
    assert with_state[-1] < 0.2 * floor, (with_state[-1], floor)
    assert without[-100:].max() > 0.5 * floor
    assert with_state[-1] < every[-1] < 0.6 * floor


def test_bad_arguments_raise_value_error():
    flight = _turning(5.0, 0.0)
    with pytest.raises(ValueError, match="groups"):
        _ideal(flight, np.zeros(3), groups=("gyro_bias", "magnetometer"))
    t, q, w, f = flight
    with pytest.raises(ValueError, match="gnss_sigma_m_s"):
        ideal_tilt_error_deg(t, q, w, f, w * 0, f * 0, np.array([1.0]), np.zeros((1, 3)), 0.0, MODEL)


def test_the_benchmark_on_a_real_jsbsim_run_gives_the_ideal_filter_its_own_drawn_errors():
    """benchmarks/ideal_filter.py on the small suite's c172x 60-deg turn (JSBSim, seeded; 0.19 deg RMSE with every
    error a state, 0.35 with none): the ideal filter, fed the run's measured-minus-true samples and fixes, stays
    well under the target, and without error states it does worse (a sign or pairing mistake in the plumbing
    would show as degrees)."""
    pytest.importorskip("jsbsim")
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import ideal_filter

    from gyrovert.sim.bench import suite

    spec = next(s for s in suite.run_list("small", "all") if s.run_id == "c172x/turn60/0")
    out = ideal_filter.compare_run(spec, {"every": (GROUPS, False, False), "none": ((), False, False)})
    assert out["every"][0] < 0.3 and out["every"][1] < 1.0, out
    assert out["every"][0] < 0.8 * out["none"][0], out
    assert np.isfinite(out["gyrovert"]).all(), out
