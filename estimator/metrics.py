"""Attitude error metrics (pure numpy): the BROAD benchmark's, and per-angle differences.

Error quaternion in the earth frame, ``q_err = q_est * inv(q_ref)``; its rotation splits into a
heading part (about the vertical) and an inclination part: inclination ``2 acos(sqrt(w^2 + z^2))``,
heading ``2 atan(|z / w|)`` (Laidig et al., BROAD, Data 6(7):72, 2021). Inclination is exactly
invariant to a constant heading offset, so it is the score of a filter that cannot see heading.
"""

from __future__ import annotations

import numpy as np

from .quaternion import conjugate_array, multiply_array

__all__ = ["inclination_error_rad", "heading_error_rad", "rmse", "wrap_angle_rad"]


def _error_quaternion(q_est: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    return multiply_array(np.asarray(q_est, float), conjugate_array(np.asarray(q_ref, float)))


def inclination_error_rad(q_est: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Tilt (roll/pitch) error between two (N, 4) attitude series, rad; NaN where ``q_ref`` is NaN."""
    e = _error_quaternion(q_est, q_ref)
    return 2.0 * np.arccos(np.clip(np.sqrt(e[..., 0] ** 2 + e[..., 3] ** 2), -1.0, 1.0))


def heading_error_rad(q_est: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Heading error between two (N, 4) attitude series, rad."""
    e = _error_quaternion(q_est, q_ref)
    return 2.0 * np.arctan(np.abs(e[..., 3] / e[..., 0]))


def wrap_angle_rad(a: np.ndarray) -> np.ndarray:
    """Wrap angles into [-pi, pi)."""
    return (np.asarray(a, float) + np.pi) % (2.0 * np.pi) - np.pi


def rmse(err: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Root mean square over the finite entries (and ``mask``, when given)."""
    err = np.asarray(err, dtype=float)
    keep = np.isfinite(err)
    if mask is not None:
        keep &= np.asarray(mask, dtype=bool)
    if not keep.any():
        return float("nan")
    return float(np.sqrt(np.mean(err[keep] ** 2)))
