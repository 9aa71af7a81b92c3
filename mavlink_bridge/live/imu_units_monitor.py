"""The live bridge's check of its IMU stream's units: raw sensor counts from an autopilot that is not ArduPilot.

MAVLink calls ``RAW_IMU`` "raw": ArduPilot fills it with milli-g and milli-rad/s, other autopilots may send
the sensor's own counts (4096 per g, 65.5 per deg/s, ...), which the unit profile then turns into nonsense the
estimator cannot tell from motion. :class:`ImuUnitMonitor` keeps the first seconds of decoded samples (SI as
the profile reads them) and checks them, from the data alone (:mod:`gyrovert.estimator.input_check`): the
accelerometer's norm at rest must be g, and the gyro scale that best predicts the accelerometer's turning in
motion must be 1 (judged once the accelerometer is known, with its norm corrected). Each finding is returned
once, as the fields of one log event, with the option to set (``--raw-accel-scale`` / ``--raw-gyro-scale``
for RAW_IMU). It never raises: a check that cannot decide waits for the next window, and after
``max_windows`` windows it stops without a word.

Cost in the bridge's loop: appending a sample (about 3 us); a window's check takes 15-80 ms (measured on the
shared 2-core machine at 200 Hz), once per 10 s of sensor time until a verdict (with the units right: once,
at the first window with motion), so at most a handful of ATTITUDE answers are that much late in the first
minute.
"""

from __future__ import annotations

import math

import numpy as np

from gyrovert.estimator import STANDARD_GRAVITY_M_S2
from gyrovert.estimator.input_check import ACCEL_NORM_TOLERANCE, gyro_scale_fit, rest_mask

from .decode import UnitProfile

__all__ = ["ImuUnitMonitor"]

_GYRO_SCALE_TOLERANCE = 1.5
"""A best-fitting gyro scale further than this factor from 1 is reported (the fit's grid is 1.26 apart)."""


class ImuUnitMonitor:
    """Collects ``window_s`` of sensor time, checks it, and again with the next window until it has a verdict."""

    def __init__(self, message: str, profile: UnitProfile, gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
                 window_s: float = 10.0, max_windows: int = 6) -> None:
        self.message = message
        self.profile = profile
        self.gravity = gravity_m_s2
        self.window_s = window_s
        self.windows_left = max_windows
        self.accel_ok: bool | None = None
        self.accel_factor = 1.0  # the correction the accelerometer needs (applied before the gyro fit)
        self.gyro_decided = False
        self.done = False
        self._rows: list[tuple[float, float, float, float, float, float, float]] = []

    def add(self, t_s: float, gyro: tuple[float, float, float], accel: tuple[float, float, float]) -> dict | None:
        """Record one sample; the fields of a report when there is one to make (at most one per sensor)."""
        if self.done:
            return None
        self._rows.append((t_s, *gyro, *accel))
        if self._rows[-1][0] - self._rows[0][0] < self.window_s:
            return None
        try:
            report = self._check(np.asarray(self._rows, float))
        except (ValueError, FloatingPointError, IndexError):  # never let a check stop the bridge
            report = None
        self._rows.clear()
        self.windows_left -= 1
        if self.gyro_decided or self.windows_left <= 0:
            self.done = True
        return report

    def _option(self, sensor: str) -> str:
        return f"--raw-{sensor}-scale" if self.message == "RAW_IMU" else ""

    def _check(self, rows: np.ndarray) -> dict | None:
        t, gyro, accel = rows[:, 0], rows[:, 1:4], rows[:, 4:7]
        keep = np.concatenate([[True], np.diff(t) > 0])
        t, gyro, accel = t[keep], gyro[keep], accel[keep]
        if len(t) < 40:
            return None
        if self.accel_ok is None:
            rest = rest_mask(t, gyro, accel)
            if rest.sum() >= 20:  # the norm in motion is no test for counts: wait for a still second
                norm = float(np.median(np.linalg.norm(accel[rest], axis=1)))
                self.accel_ok = not (norm > 0 and abs(norm / self.gravity - 1.0) > ACCEL_NORM_TOLERANCE)
                if not self.accel_ok:
                    self.accel_factor = self.gravity / norm
                    return self._report("accelerometer", f"norm at rest is {norm:.4g} m/s^2 as the "
                                        f"{self.profile.name} profile reads {self.message}, not g = "
                                        f"{self.gravity:.5g}", "accel",
                                        self.profile.raw_accel_m_s2_per_lsb * self.accel_factor)
        if self.accel_ok is None:
            return None
        scale, err, err1, windows = gyro_scale_fit(t, gyro, accel * self.accel_factor, self.gravity,
                                                   max_windows=100)
        if not math.isfinite(scale):
            return None
        self.gyro_decided = True
        if abs(math.log(scale)) > math.log(_GYRO_SCALE_TOLERANCE) and err < 0.5 * err1:
            return self._report("gyro", f"rates are {1 / scale:.3g} times what the accelerometer's turning shows "
                                f"({windows} windows of motion: median error {err1:.3g} deg as read, {err:.3g} deg "
                                f"scaled by {scale:.3g})", "gyro", self.profile.raw_gyro_rad_s_per_lsb * scale)
        return None

    def _report(self, sensor: str, found: str, kind: str, scale: float) -> dict:
        option = self._option(kind)
        fix = (f"set {option} {scale:.4g} (the autopilot may send raw sensor counts)" if option else
               f"{self.message} is not in the units MAVLink specifies: check the autopilot's IMU configuration")
        return {"detail": f"{self.message} {sensor} {found}; {fix}", "message": self.message,
                "suggested_scale": float(scale) if option else None, "option": option or None}
