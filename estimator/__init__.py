"""gyrovert's estimator: pure math, no I/O, no clocks, no logging (numpy only).

The paper's complementary filter (``docs/theory.md``, eqs. 1-8) generalised to 3-D attitude:
quaternion gyro integration with a first-order correction toward the accelerometer tilt.
Frames: body FRD, earth NED; quaternions Hamilton ``[w, x, y, z]``, body -> NED; SI units.
"""

from . import metrics, quaternion, tuning
from ._compiled import backend
from .batch import Estimate, estimate, estimate_offline
from .complementary import ComplementaryFilter
from .constants import STANDARD_GRAVITY_M_S2
from .heading import HeadingFilter, HeadingParams, HeadingSource, MagCalibration, estimate_heading
from .nine_axis import NineAxisFilter
from .params import DEFAULT_TAU_S, FilterParams
from .reference import PerAxisComplementaryFilter
from .tilt import accel_tilt, accel_tilt_array, accel_tilt_quaternion_array, accel_tilt_sigma_rad
from .types import Attitude, Diagnostics, FilterState, ImuSample, Status

__all__ = [
    "Attitude",
    "ComplementaryFilter",
    "DEFAULT_TAU_S",
    "Diagnostics",
    "Estimate",
    "FilterParams",
    "FilterState",
    "HeadingFilter",
    "HeadingParams",
    "HeadingSource",
    "MagCalibration",
    "NineAxisFilter",
    "ImuSample",
    "PerAxisComplementaryFilter",
    "STANDARD_GRAVITY_M_S2",
    "Status",
    "accel_tilt",
    "backend",
    "accel_tilt_array",
    "accel_tilt_quaternion_array",
    "accel_tilt_sigma_rad",
    "estimate",
    "estimate_heading",
    "estimate_offline",
    "metrics",
    "quaternion",
    "tuning",
]
