"""The bridge's magnetometer heading: the heading stage after the tilt filter, its declination, and the
NAMED_VALUE_FLOAT values it adds (``gv_magdist`` 1 while the field is disturbed, ``gv_hdgsrc`` 0 gyro /
1 magnetometer / 2 GNSS)."""

from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import replace

from gyrovert.estimator import Attitude, Status
from gyrovert.estimator.heading import HeadingDiagnostics, HeadingFilter, HeadingParams
from gyrovert.estimator.nine_axis import with_heading

from .logfmt import event

__all__ = ["BridgeHeading"]

_NO_MAG_WARN_S = 5.0


class BridgeHeading:
    """``update(att, gyro, mag, counts)`` -> the attitude with the magnetometer's heading (or ``att`` as it
    is with ``--mag off``). Never raises on bad input: the heading stage skips and counts it."""

    def __init__(self, mode: str, declination: str, max_gap_s: float) -> None:
        self.mode = mode
        self.wmm_pending = declination == "wmm"
        decl = 0.0 if self.wmm_pending else math.radians(float(declination))
        self.filter = None if mode == "off" else HeadingFilter(HeadingParams(declination_rad=decl,
                                                                             max_gap_s=max_gap_s))
        self.last: HeadingDiagnostics | None = None
        self._first_t: float | None = None
        self._mag_seen = False
        self._warned = False
        self.missing_warning = False
        """``--mag on`` and no magnetometer in the first 5 s of samples (the bridge counts it once)."""

    def on_position(self, msg, log: logging.Logger) -> None:
        """The first GNSS fix sets the declination from the World Magnetic Model (once)."""
        lat, lon, alt = int(msg.lat) * 1e-7, int(msg.lon) * 1e-7, int(msg.alt) * 1e-3
        if not self.wmm_pending or self.filter is None or (lat == 0 and lon == 0):
            return
        if not (abs(lat) <= 90.0 and abs(lon) <= 180.0 and -1000.0 < alt < 100000.0):
            return  # not a position (a corrupt or unset message): wait for a real fix
        self.wmm_pending = False
        from ..files.heading_setup import wmm_declination_deg

        try:
            d = wmm_declination_deg(lat, lon, alt)
        except ImportError:
            event(log, logging.WARNING, "declination", detail="pygeomag is not installed: heading stays magnetic "
                  "(pip install 'gyrovert[mag]', or give --declination DEG)")
            return
        except (ValueError, ArithmeticError) as exc:
            event(log, logging.WARNING, "declination", detail=f"World Magnetic Model failed ({exc}): heading stays "
                  "magnetic")
            return
        self.filter.params = replace(self.filter.params, declination_rad=math.radians(d))
        event(log, logging.INFO, "declination", detail="World Magnetic Model at the first GNSS fix",
              declination_deg=round(d, 2))

    def update(self, att: Attitude, gyro, mag, counts: Counter) -> Attitude:
        if self.filter is None:
            return att
        if mag is None and not self._mag_seen:  # no magnetometer yet: the heading is the tilt filter's, at no cost
            self._no_mag(att)
            return att
        st = att.diagnostics.status
        q, self.last = self.filter.update(att.t_s, att.q, att.rates_rad_s, mag, bool(st & Status.AIDED_VELOCITY))
        if mag is not None:
            self._mag_seen = True
            counts["mag_samples"] += 1
            if self.last.disturbed:
                counts["mag_disturbed_samples"] += 1
        return with_heading(att, q)

    def _no_mag(self, att: Attitude) -> None:
        """With ``--mag on``, count once that no magnetometer came within the first seconds."""
        if self.mode == "on" and not self._warned:
            self._first_t = att.t_s if self._first_t is None else self._first_t
            if att.t_s - self._first_t > _NO_MAG_WARN_S:
                self._warned = True
                self.missing_warning = True

    def diagnostic_values(self) -> dict[str, float]:
        if self.last is None:
            return {}
        return {"gv_magdist": 1.0 if self.last.disturbed else 0.0, "gv_hdgsrc": float(int(self.last.source))}
