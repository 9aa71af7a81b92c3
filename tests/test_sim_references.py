"""The reference estimators' adapters: frames in and out (VQF and Fusion are z-up), and graceful absence."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from gyrovert.estimator import metrics, quaternion
from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2 as G0
from gyrovert.sim.bench import references

RATE = 200.0


def _static(roll_deg: float, pitch_deg: float, seconds: float = 20.0):
    """A sensor at rest at the given attitude: zero rates, specific force = -g rotated into the body."""
    n = int(seconds * RATE)
    t = np.arange(1, n + 1) / RATE
    q = np.asarray(quaternion.from_euler(math.radians(roll_deg), math.radians(pitch_deg), 0.3))
    f_body = quaternion.rotate_earth_to_body(*q, 0.0, 0.0, -G0)
    return t, np.zeros((n, 3)), np.tile(f_body, (n, 1)), np.tile(q, (n, 1))


def test_frd_flu_conversions():
    np.testing.assert_allclose(references.frd_to_flu([[0.0, 0.0, -G0]]), [[0.0, 0.0, G0]])
    # FLU -> z-up identity is FRD -> NED identity
    np.testing.assert_allclose(references.q_up_to_ned(np.array([1.0, 0, 0, 0])), [1.0, 0, 0, 0])
    # a +10 deg rotation about FLU y (nose down in FLU) is -10 deg about FRD y: nose down too
    a = math.radians(10)
    q_up = np.array([math.cos(a / 2), 0.0, math.sin(a / 2), 0.0])
    _, pitch, _ = quaternion.to_euler(*references.q_up_to_ned(q_up))
    assert pitch == pytest.approx(-a)


@pytest.mark.parametrize("name", ["vqf", "fusion", "plain", "accel_only"])
@pytest.mark.parametrize("roll_deg,pitch_deg", [(0.0, 0.0), (25.0, -10.0), (-40.0, 15.0)])
def test_a_static_sensor_gives_its_tilt_through_each_adapter(name, roll_deg, pitch_deg):
    if name == "vqf":
        pytest.importorskip("vqf", reason="vqf (bench/test extra) not installed")
    if name == "fusion":
        pytest.importorskip("imufusion", reason="imufusion (bench/test extra) not installed")
    t, w, f, q_true = _static(roll_deg, pitch_deg)
    q = references.run_reference(name, t, w, f)
    err = np.degrees(metrics.inclination_error_rad(q[-int(RATE):], q_true[-int(RATE):]))
    assert err.max() < 0.05, f"{name}: level/tilted static sensor reads {err.max():.3f} deg of tilt error"
    roll, pitch, _ = quaternion.to_euler_array(q[-1])
    assert math.degrees(roll) == pytest.approx(roll_deg, abs=0.05)
    assert math.degrees(pitch) == pytest.approx(pitch_deg, abs=0.05)


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("name", ["vqf", "fusion", "plain"])
def test_a_rotating_sensor_is_followed_with_the_right_sign(name, axis):
    """Gyro sign check: roll (or pitch) at 20 deg/s for 2 s from level; the estimate must turn the same way."""
    if name != "plain":
        pytest.importorskip({"vqf": "vqf", "fusion": "imufusion"}[name])
    n = int(4 * RATE)
    t = np.arange(1, n + 1) / RATE
    rate = np.where(t <= 2.0, math.radians(20.0), 0.0)
    angle = np.cumsum(rate) / RATE
    zeros = np.zeros(n)
    q_true = quaternion.from_euler_array(angle if axis == 0 else zeros, angle if axis == 1 else zeros, zeros)
    f = np.array([quaternion.rotate_earth_to_body(*qt, 0.0, 0.0, -G0) for qt in q_true])
    w = np.zeros((n, 3))
    w[:, axis] = rate
    q = references.run_reference(name, t, w, f)
    est = quaternion.to_euler_array(q)[axis]
    assert math.degrees(est[int(2.0 * RATE)]) == pytest.approx(40.0, abs=1.0)


def test_missing_reference_packages_degrade_to_unavailable(monkeypatch):
    monkeypatch.setitem(sys.modules, "vqf", None)  # import vqf now raises ImportError
    monkeypatch.setitem(sys.modules, "imufusion", None)
    t, w, f, _ = _static(0.0, 0.0, seconds=1.0)
    for name in ("vqf", "fusion"):
        with pytest.raises(references.UnavailableError, match="not installed"):
            references.run_reference(name, t, w, f)
