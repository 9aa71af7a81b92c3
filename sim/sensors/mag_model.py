"""A magnetometer model for the bench: the Earth's field at the flight's position, seen through the vehicle.

    m_body = S (R(q)^T (B_earth + B_magnet(t))) + b_hard + k_throttle * throttle(t) + noise

``B_earth`` (NED, gauss) is the World Magnetic Model at the position (``pygeomag``, when installed; else
the field at the default position, 47 N 8 E, written out below), ``S`` the soft-iron matrix (scale and
cross-coupling of the vehicle's steel and the sensor's axes), ``b_hard`` the hard-iron offset (magnetised
parts, body-fixed), ``k_throttle`` a body-fixed field proportional to throttle (motor and battery currents,
what ArduPilot's ``COMPASS_MOT`` compensates), ``B_magnet`` passing external magnets (steel hangars, a
car, a magnet moved past the aircraft) as field bumps in NED, and white noise of the given density.
Seeded: the same seed gives the same record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gyrovert.estimator import quaternion

__all__ = ["DEFAULT_FIELD_NED_GAUSS", "MagnetPass", "MagnetometerModel", "earth_field_ned_gauss",
           "simulate_magnetometer"]

DEFAULT_FIELD_NED_GAUSS = (0.2155, 0.0138, 0.4332)
"""WMM2025 at 47.37 N, 8.54 E, 400 m, 2026.9 (pygeomag 1.1.0): north, east, down in gauss (48.4 uT total,
dip 63.5 deg, declination 3.7 deg E). The bench's JSBSim flights start near there."""


def earth_field_ned_gauss(lat_deg: float, lon_deg: float, alt_m: float = 0.0, year: float = 2027.5
                          ) -> tuple[float, float, float]:
    """The World Magnetic Model's field (north, east, down) in gauss; raises ImportError without pygeomag."""
    from pygeomag import GeoMag

    r = GeoMag().calculate(glat=lat_deg, glon=lon_deg, alt=alt_m / 1000.0, time=year, allow_date_outside_lifespan=True)
    return (r.x * 1e-5, r.y * 1e-5, r.z * 1e-5)  # nT -> gauss


@dataclass(frozen=True)
class MagnetPass:
    """An external magnet (a dipole) passing the vehicle on a straight line: its field falls with the cube of
    the distance, ``peak_ned_gauss * (1 + ((t - t_s) / closest_s)^2)^(-3/2)``, ``closest_s`` = the closest
    distance divided by the speed (the direction is held fixed: the disturbance, not the dipole's geometry,
    is what is tested)."""

    t_s: float
    closest_s: float
    peak_ned_gauss: tuple[float, float, float]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.closest_s) and self.closest_s > 0):
            raise ValueError(f"closest_s must be a time > 0 in s (closest distance / speed), got {self.closest_s!r}")

    def field(self, t: np.ndarray) -> np.ndarray:
        x = (np.asarray(t, float) - self.t_s) / self.closest_s
        return (1.0 + x * x)[:, None] ** -1.5 * np.asarray(self.peak_ned_gauss, float)


@dataclass(frozen=True)
class MagnetometerModel:
    """Error model of the magnetometer (gauss); defaults: a calibrated drone compass."""

    field_ned_gauss: tuple[float, float, float] = DEFAULT_FIELD_NED_GAUSS
    """The Earth's field at the flight, NED, gauss (see :func:`earth_field_ned_gauss`)."""
    noise_gauss_sqrt_hz: float = 0.0003
    """White noise density, gauss/sqrt(Hz) (an IST8310 / RM3100-class sensor: about 3 mG RMS at 100 Hz)."""
    hard_iron_gauss: tuple[float, float, float] = (0.0, 0.0, 0.0)
    soft_iron: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    throttle_gauss: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Body-fixed field at full throttle (gauss): motor and battery currents. Typical uncompensated: 0.05-0.2 G."""
    magnets: tuple[MagnetPass, ...] = field(default_factory=tuple)
    rate_hz: float = 100.0
    """Output rate; between outputs the samples are NaN (not measured)."""

    def __post_init__(self) -> None:
        for name in ("noise_gauss_sqrt_hz",):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite density >= 0 in gauss/sqrt(Hz), got {v!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be a rate > 0 in Hz, got {self.rate_hz!r}")
        for name in ("field_ned_gauss", "hard_iron_gauss", "throttle_gauss"):
            v = np.asarray(getattr(self, name), float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be 3 finite numbers in gauss, got {getattr(self, name)!r}")
        s = np.asarray(self.soft_iron, float)
        if s.shape != (3, 3) or not np.all(np.isfinite(s)) or abs(np.linalg.det(s)) < 1e-9:
            raise ValueError(f"soft_iron must be an invertible 3x3 matrix, got {self.soft_iron!r}")


def simulate_magnetometer(t_s: np.ndarray, q_true: np.ndarray, model: MagnetometerModel | None = None, *,
                          throttle: np.ndarray | None = None, seed: int = 0) -> np.ndarray:
    """(N, 3) magnetometer readings, gauss, body FRD, at the samples of ``model.rate_hz`` (NaN between)."""
    m = model or MagnetometerModel()
    t = np.asarray(t_s, float)
    n = len(t)
    b_ned = np.broadcast_to(np.asarray(m.field_ned_gauss, float), (n, 3)).copy()
    for magnet in m.magnets:
        b_ned += magnet.field(t)
    body = quaternion.rotate_array(quaternion.conjugate_array(np.asarray(q_true, float)), b_ned)
    out = body @ np.asarray(m.soft_iron, float).T + np.asarray(m.hard_iron_gauss, float)
    if throttle is not None:
        out += np.asarray(throttle, float).reshape(-1, 1) * np.asarray(m.throttle_gauss, float)
    rng = np.random.default_rng(seed)
    out += rng.standard_normal((n, 3)) * m.noise_gauss_sqrt_hz * math.sqrt(m.rate_hz)
    # one output per 1 / rate_hz: the first sample of each period
    slot = np.floor((t - t[0]) * m.rate_hz + 1e-9).astype(np.int64) if n else np.zeros(0, np.int64)
    first = np.ones(n, bool)
    first[1:] = slot[1:] != slot[:-1]
    out[~first] = np.nan
    return out
