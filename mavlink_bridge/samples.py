"""The SI sample table: what every source (live link, log readers, CSV files, the simulator) hands the
estimator, and the one sample type of the project.

Columns are numpy arrays in SI units, body FRD / earth NED. The optional columns are None when the source
has no such sensor, and NaN at samples where it was not measured (GPS at 5 Hz beside an IMU at 400 Hz):
the estimator reads an aiding value at the sample it belongs to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ImuTable"]


@dataclass
class ImuTable:
    """IMU samples as columns, SI units, body FRD / NED."""

    t_s: np.ndarray
    """(N,) sensor time, s, increasing."""
    gyro_rad_s: np.ndarray
    """(N, 3) body rates, rad/s, body FRD."""
    accel_m_s2: np.ndarray
    """(N, 3) specific force, m/s^2, body FRD: level and at rest (0, 0, -9.81)."""
    mag_gauss: np.ndarray | None = None
    """(N, 3) magnetic field, gauss, body FRD; None: no magnetometer."""
    airspeed_m_s: np.ndarray | None = None
    """(N,) true airspeed, m/s, NaN where not measured; None: no airspeed sensor."""
    vel_ned_m_s: np.ndarray | None = None
    """(N, 3) GNSS velocity in NED, m/s, NaN where not measured; None: no GNSS."""

    def __len__(self) -> int:
        return len(self.t_s)
