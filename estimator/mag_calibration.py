"""Hard- and soft-iron calibration of a magnetometer: ``m = matrix @ (m_raw - offset)``, and the autopilot's own
(ArduPilot ``COMPASS_OFS*``, ``COMPASS_DIA*``, ``COMPASS_ODI*``) turned into it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["MagCalibration"]


@dataclass(frozen=True)
class MagCalibration:
    """Hard- and soft-iron calibration: ``m = matrix @ (m_raw - offset)``, in the magnetometer's own unit.

    ``offset``: hard iron (the field the vehicle's own magnetised parts add), in the input's unit.
    ``matrix``: soft iron (3x3, row-major), dimensionless; identity when not calibrated.
    """

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    matrix: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def __post_init__(self) -> None:
        off = tuple(float(v) for v in self.offset) if _is_seq(self.offset) else ()
        if len(off) != 3 or not all(math.isfinite(v) for v in off):
            raise ValueError(f"MagCalibration.offset must be 3 finite numbers (hard iron, input unit), got "
                             f"{self.offset!r}")
        rows = tuple(tuple(float(v) for v in r) for r in self.matrix) if _is_seq(self.matrix) else ()
        if len(rows) != 3 or any(len(r) != 3 for r in rows) or not all(math.isfinite(v) for r in rows for v in r):
            raise ValueError(f"MagCalibration.matrix must be 3x3 finite numbers (soft iron), got {self.matrix!r}")
        if abs(float(np.linalg.det(np.array(rows)))) < 1e-9:
            raise ValueError(f"MagCalibration.matrix must be invertible (a soft-iron correction), got {rows!r}")
        object.__setattr__(self, "offset", off)
        object.__setattr__(self, "matrix", rows)

    @classmethod
    def from_ardupilot(cls, params: dict[str, float], instance: int = 1, unit_per_mgauss: float = 1e-3
                       ) -> MagCalibration:
        """From ArduPilot's ``COMPASS_OFS*``, ``COMPASS_DIA*``, ``COMPASS_ODI*`` (``instance`` 1 has no digit,
        2 and 3 are ``COMPASS_OFS2_X`` ...). ArduPilot corrects ``field = M (raw + OFS)`` with OFS in milligauss
        (AP_Compass ``_calibrate``), so the offset here is ``-OFS``, scaled to the input's unit
        (``unit_per_mgauss``: 1e-3 for gauss, 0.1 for uT, 1 for milligauss). Missing entries keep the
        identity / zero; a DIA of 0 (never calibrated) means 1."""
        n = "" if instance == 1 else str(instance)

        def get(name: str, default: float) -> float:
            v = params.get(name)
            return default if v is None or not math.isfinite(float(v)) else float(v)

        ofs = tuple(-get(f"COMPASS_OFS{n}_{a}", 0.0) * unit_per_mgauss for a in "XYZ")
        dia = [get(f"COMPASS_DIA{n}_{a}", 1.0) or 1.0 for a in "XYZ"]
        odi = [get(f"COMPASS_ODI{n}_{a}", 0.0) for a in "XYZ"]
        m = ((dia[0], odi[0], odi[1]), (odi[0], dia[1], odi[2]), (odi[1], odi[2], dia[2]))
        return cls(offset=ofs, matrix=m)

    def apply(self, mx: float, my: float, mz: float) -> tuple[float, float, float]:
        ox, oy, oz = self.offset
        x, y, z = mx - ox, my - oy, mz - oz
        (a, b, c), (d, e, f), (g, h, i) = self.matrix
        return a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z

    def apply_array(self, m: np.ndarray) -> np.ndarray:
        return (np.asarray(m, float) - np.array(self.offset)) @ np.array(self.matrix).T


def _is_seq(v: object) -> bool:
    return isinstance(v, tuple | list | np.ndarray)
