"""Where a record is still, and whether its accelerometer clips: the checks before an Allan analysis.

An Allan deviation of a moving sensor measures the motion, not the noise. The still parts of a
record are found without knowing the sensor's noise beforehand: the record is cut into windows
(1 s by default), and a window is *quiet* when the spread of its gyro and accelerometer samples is
within ``factor`` times that of the quietest windows (the 5th percentile, the sensor's own noise
floor), its mean has not moved from the previous window's by more than the noise allows, and it
holds no timestamp gap. The still segment is the longest run of quiet windows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["StillSegment", "WindowStats", "window_stats", "longest_still_segment", "quiet_fraction",
           "clipped_samples"]

_FLOOR_PERCENTILE = 5.0
"""The windows' spread at this percentile is taken as the sensor's noise floor."""

_MEAN_STEP_SIGMAS = 8.0
"""Consecutive quiet windows whose means differ by more than this many standard errors are a move."""


@dataclass(frozen=True)
class WindowStats:
    """Per-window statistics of a record (window ``k`` holds samples ``edges[k]:edges[k+1]``)."""

    edges: np.ndarray
    quiet: np.ndarray
    """(W,) bool: the window is still."""
    gyro_spread: np.ndarray
    accel_spread: np.ndarray
    """(W,) RMS over the three axes of the per-axis standard deviation in the window."""
    gyro_floor: float
    accel_floor: float


@dataclass(frozen=True)
class StillSegment:
    """A still part of a record: samples ``start_index:end_index`` (end exclusive)."""

    start_index: int
    end_index: int
    start_t_s: float
    end_t_s: float

    @property
    def duration_s(self) -> float:
        return self.end_t_s - self.start_t_s


def window_stats(t_s: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, *, window_s: float = 1.0,
                 factor: float = 2.0) -> WindowStats:
    """Cut the record into windows of ``window_s`` (at least 20 samples) and mark the quiet ones."""
    t = np.asarray(t_s, dtype=float).reshape(-1)
    gyro = np.asarray(gyro_rad_s, dtype=float).reshape(-1, 3)
    accel = np.asarray(accel_m_s2, dtype=float).reshape(-1, 3)
    n = len(t)
    if gyro.shape[0] != n or accel.shape[0] != n:
        raise ValueError(f"t_s, gyro_rad_s and accel_m_s2 must have the same length, got {n}, "
                         f"{gyro.shape[0]}, {accel.shape[0]}")
    if not (math.isfinite(window_s) and window_s > 0 and factor > 1):
        raise ValueError(f"window_s must be > 0 s and factor > 1, got {window_s!r}, {factor!r}")
    if n < 40:
        raise ValueError(f"a record of {n} samples is too short to find a still segment (40 or more expected)")
    dt = np.diff(t)
    period = float(np.median(dt))
    per_window = max(20, int(round(window_s / period)))
    n_win = n // per_window
    if n_win < 1:
        raise ValueError(f"a record of {n} samples is shorter than one {window_s} s window")
    edges = np.arange(n_win + 1) * per_window

    def spread_and_mean(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = x[:n_win * per_window].reshape(n_win, per_window, 3)
        return np.sqrt(np.mean(w.std(axis=1) ** 2, axis=1)), w.mean(axis=1)

    g_spread, g_mean = spread_and_mean(gyro)
    a_spread, a_mean = spread_and_mean(accel)
    g_floor = float(np.percentile(g_spread, _FLOOR_PERCENTILE))
    a_floor = float(np.percentile(a_spread, _FLOOR_PERCENTILE))
    tiny = 1e-12
    quiet = (g_spread <= factor * g_floor + tiny) & (a_spread <= factor * a_floor + tiny)
    # A slow, smooth move (a tilt, a turn) keeps the spread low but shifts the mean.
    se = math.sqrt(2.0 / per_window) * _MEAN_STEP_SIGMAS
    g_step = np.linalg.norm(np.diff(g_mean, axis=0), axis=1) > se * factor * g_floor + tiny
    a_step = np.linalg.norm(np.diff(a_mean, axis=0), axis=1) > se * factor * a_floor + tiny
    moved = np.concatenate([[False], g_step | a_step])
    quiet &= ~moved
    # A gap inside a window (lost samples, a paused log) breaks the uniform sampling Allan needs.
    gap = np.concatenate([dt > 2.0 * period, [False]])
    gap_windows = np.add.reduceat(gap[:n_win * per_window].astype(int), edges[:-1]) > 0
    quiet &= ~gap_windows
    return WindowStats(edges=edges, quiet=quiet, gyro_spread=g_spread, accel_spread=a_spread,
                       gyro_floor=g_floor, accel_floor=a_floor)


def longest_still_segment(t_s: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, *,
                          window_s: float = 1.0, factor: float = 2.0) -> StillSegment | None:
    """The longest run of quiet windows, less one window at each end (the settling after and the
    start of a move before); None when no run of three or more quiet windows exists."""
    stats = window_stats(t_s, gyro_rad_s, accel_m_s2, window_s=window_s, factor=factor)
    t = np.asarray(t_s, dtype=float).reshape(-1)
    best, best_len, k = None, 0, 0
    q = stats.quiet
    while k < len(q):
        if q[k]:
            j = k
            while j + 1 < len(q) and q[j + 1]:
                j += 1
            if j - k + 1 > best_len:
                best, best_len = (k, j), j - k + 1
            k = j + 1
        else:
            k += 1
    if best is None or best_len < 3:
        return None
    first, last = best
    reaches_end = last == len(q) - 1
    if first > 0:  # trim the window next to a move: its samples may belong to it
        first += 1
    if not reaches_end:
        last -= 1
    start = int(stats.edges[first])
    end = len(t) if reaches_end else int(stats.edges[last + 1])
    return StillSegment(start_index=start, end_index=end, start_t_s=float(t[start]), end_t_s=float(t[end - 1]))


def quiet_fraction(t_s: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, *,
                   window_s: float = 1.0, floor: tuple[float, float] | None = None, factor: float = 2.0
                   ) -> float:
    """Fraction of the windows of a segment that are quiet.

    ``floor`` = (gyro, accel) noise floors from the whole record: a segment that moves all the way
    through has no quiet windows of its own to measure a floor from.
    """
    stats = window_stats(t_s, gyro_rad_s, accel_m_s2, window_s=window_s, factor=factor)
    if floor is None:
        return float(np.mean(stats.quiet))
    g_floor, a_floor = floor
    quiet = (stats.gyro_spread <= factor * g_floor + 1e-12) & (stats.accel_spread <= factor * a_floor + 1e-12)
    return float(np.mean(quiet))


def clipped_samples(accel_m_s2: np.ndarray, *, gravity_m_s2: float = 9.80665, min_repeats: int = 3
                    ) -> np.ndarray:
    """(3,) number of samples per axis that sit at the axis's range limit.

    A clipping accelerometer repeats its full-scale value exactly; a quantised one repeats every value,
    so only an extreme beyond 1.5 g (no full-scale range is smaller than 2 g) repeated at least
    ``min_repeats`` times counts. Clipped samples bias the VRW and the tilt low and must be cut.
    """
    a = np.asarray(accel_m_s2, dtype=float).reshape(-1, 3)
    counts = np.zeros(3, dtype=np.int64)
    if len(a) == 0:
        return counts
    for axis in range(3):
        col = a[:, axis]
        for extreme in (col.max(), col.min()):
            if abs(extreme) < 1.5 * gravity_m_s2:
                continue
            at_limit = int(np.count_nonzero(col == extreme))
            if at_limit >= min_repeats:
                counts[axis] += at_limit
    return counts
