"""Sensor noise from a static record: overlapping Allan deviation and the IEEE Std 952 slope fits.

Eq. (7) needs the gyro angle random walk ``N`` and the accelerometer velocity random walk ``V``;
the datasheet's "typical" figures are not the part on the vehicle. A still record measures them.
The rate samples ``y`` (rad/s or m/s^2) are integrated to ``x`` (rad or m/s) and the overlapping
Allan variance of cluster time ``tau = m T`` is

    sigma^2(tau) = sum_k (x[k+2m] - 2 x[k+m] + x[k])^2 / (2 tau^2 (N + 1 - 2m))

(NIST SP 1065 eq. 13, the estimator ``allantools.oadev`` computes; the tests check the two agree).
Each noise process has its own slope on the log-log curve (IEEE Std 952-1997, annex C), with the
two-sided PSD convention that makes ``N`` the white rate-noise density:

=====================  ============================  ==========  ===============================
process                coefficient                   ADEV slope  read at
=====================  ============================  ==========  ===============================
white rate noise       N (ARW, or VRW for accel.)    -1/2        the -1/2 line at tau = 1 s
bias instability       B (flicker, 1/f)              0           the flat minimum / 0.664
rate random walk       K (RRW)                       +1/2        the +1/2 line at tau = 3 s
=====================  ============================  ==========  ===============================

Because the noises add in variance, every line drawn from a coefficient lies on or below the
curve: a coefficient read where its slope does not yet show is an *upper bound*, and is flagged so.

Confidence intervals come from the equivalent degrees of freedom of the overlapping estimator for
the noise type of the local slope (NIST SP 1065 table 5, as ``allantools.edf_simple``) and the
chi-squared distribution (Wilson-Hilferty approximation: numpy only, within a few percent of the
exact quantile for 3 degrees of freedom or more).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "AllanCurve",
    "NoiseTerm",
    "AxisNoise",
    "BIAS_INSTABILITY_FACTOR",
    "MIN_RELIABLE_CLUSTERS",
    "BIAS_INSTABILITY_MIN_CLUSTERS",
    "ONE_SIGMA_CONFIDENCE",
    "allan_deviation",
    "cluster_sizes",
    "edf_overlapping",
    "chi2_quantile",
    "identify_axis_noise",
]

BIAS_INSTABILITY_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""0.664: the flicker floor of the Allan deviation is ``0.664 B`` (IEEE Std 952, eq. C.9)."""

MIN_RELIABLE_CLUSTERS = 9
"""Cluster times with fewer independent clusters ``floor(N/m)`` than this (about +-25 % per point,
IEEE Std 952) are drawn but not used to read a coefficient."""

BIAS_INSTABILITY_MIN_CLUSTERS = 20
"""The floor is read only from points with this many clusters: flicker noise has a long memory, and
a point with fewer clusters scatters by 30 % and more between records (seen in seeded simulations)."""

ONE_SIGMA_CONFIDENCE = math.erf(1.0 / math.sqrt(2.0))
"""0.683, the usual confidence of Allan-deviation error bars (and allantools' default)."""

_WHITE_SLOPE_TOLERANCE = 0.08
"""A point belongs to the white-noise (-1/2) region when its local slope is <= -1/2 + this."""

_RANDOM_WALK_SLOPE_TOLERANCE = 0.12
"""A point belongs to the rate-random-walk (+1/2) region when its local slope is >= 1/2 - this."""

_FLOOR_TOLERANCE = 0.15
"""The flat floor is the run of points around the minimum within this fraction of it."""

_WHITE_SHARE_AT_FLOOR = 0.3
"""The minimum is no floor when the white noise's ``N^2 / tau`` is this share of its variance or more."""

_SLOPE_WINDOW_DECADES = 0.15
"""Half-width (in decades of tau) of the window the local slope is regressed over."""


@dataclass(frozen=True)
class AllanCurve:
    """An overlapping Allan deviation with its error bars; arrays are indexed by cluster time."""

    tau_s: np.ndarray
    """Cluster times ``m T`` in s."""
    adev: np.ndarray
    """Overlapping Allan deviation, in the unit of the input rate (rad/s, m/s^2)."""
    clusters: np.ndarray
    """Independent (non-overlapping) clusters ``floor(N / m)`` behind each point."""
    edf: np.ndarray
    """Equivalent degrees of freedom of each point (NIST SP 1065 table 5)."""
    ci_low: np.ndarray
    ci_high: np.ndarray
    """The ``confidence`` interval of each point."""
    slope: np.ndarray
    """Local log-log slope ``d log(adev) / d log(tau)``, regressed over +-0.15 decade."""
    confidence: float
    n_samples: int
    sample_period_s: float

    @property
    def reliable(self) -> np.ndarray:
        """Points with at least :data:`MIN_RELIABLE_CLUSTERS` independent clusters."""
        return self.clusters >= MIN_RELIABLE_CLUSTERS

    @property
    def duration_s(self) -> float:
        return self.n_samples * self.sample_period_s


@dataclass(frozen=True)
class NoiseTerm:
    """One coefficient read from an Allan curve."""

    value: float
    """The coefficient; NaN when the curve gave nothing to read it from."""
    ci_low: float
    ci_high: float
    """Its confidence interval (that of the Allan-deviation point it was read from)."""
    tau_s: float
    """Cluster time of that point, in s."""
    upper_bound: bool
    """True when the record does not show this term's slope: the true value is at most ``value``."""
    note: str
    """Why the term is an upper bound or missing; empty when it was identified."""

    @property
    def identified(self) -> bool:
        return math.isfinite(self.value) and not self.upper_bound


@dataclass(frozen=True)
class AxisNoise:
    """The noise of one sensor axis, read from its Allan curve."""

    white: NoiseTerm
    """White rate noise ``N``: the gyro ARW in rad/sqrt(s), or the accelerometer VRW in m/s/sqrt(s)."""
    bias_instability: NoiseTerm
    """Bias instability ``B`` in rad/s or m/s^2."""
    random_walk: NoiseTerm
    """Rate random walk ``K`` in rad/s/sqrt(s), or acceleration random walk in m/s^2/sqrt(s)."""
    curve: AllanCurve
    mean: float
    """Mean of the record (the constant bias, plus gravity on an accelerometer axis)."""


def cluster_sizes(n_samples: int, per_decade: int = 12, max_fraction: float = 0.25) -> np.ndarray:
    """Log-spaced cluster sizes ``m`` from 1 to ``max_fraction * n_samples`` (distinct integers)."""
    if n_samples < 8:
        raise ValueError(f"an Allan deviation needs at least 8 samples, got {n_samples}")
    m_max = max(1, int(n_samples * max_fraction))
    count = int(math.ceil(per_decade * math.log10(m_max))) + 1
    return np.unique(np.round(np.logspace(0.0, math.log10(m_max), max(count, 2))).astype(np.int64))


def edf_overlapping(n_phase: int, m: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Equivalent degrees of freedom of the overlapping Allan variance (NIST SP 1065 table 5).

    ``n_phase`` is the number of integrated samples (rate samples + 1), ``m`` the cluster sizes,
    ``alpha`` the exponent of the frequency PSD (+2 white PM ... 0 white FM, -1 flicker FM,
    -2 random-walk FM), per point. The same simple formulas as ``allantools.edf_simple``.
    """
    N = float(n_phase)
    m = np.asarray(m, dtype=float)
    alpha = np.broadcast_to(np.asarray(alpha), m.shape)
    out = np.empty_like(m)
    with np.errstate(divide="ignore", invalid="ignore"):
        wpm = (N + 1) * (N - 2 * m) / (2 * (N - m))
        fpm = np.exp(np.sqrt(np.log((N - 1) / (2 * m)) * np.log((2 * m + 1) * (N - 1) / 4)))
        wfm = (3 * (N - 1) / (2 * m) - 2 * (N - 2) / N) * (4 * m**2 / (4 * m**2 + 5))
        ffm = np.where(m == 1, 2 * (N - 2) / (2.3 * N - 4.9), 5 * N**2 / (4 * m * (N + 3 * m)))
        rwfm = (N - 2) / (m * (N - 3) ** 2) * ((N - 1) ** 2 - 3 * m * (N - 1) + 4 * m**2)
    for a, values in ((2, wpm), (1, fpm), (0, wfm), (-1, ffm), (-2, rwfm)):
        out = np.where(alpha == a, values, out)
    return np.maximum(out, 1.0)


def _normal_quantile(p: float) -> float:
    """Inverse of the standard normal CDF by bisection on ``erf`` (stdlib only; 1e-12 accurate)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"a probability strictly between 0 and 1 is expected, got {p!r}")
    lo, hi = -40.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * (1.0 + math.erf(mid / math.sqrt(2.0))) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def chi2_quantile(p: float, dof: np.ndarray) -> np.ndarray:
    """The ``p`` quantile of chi-squared with ``dof`` degrees of freedom (Wilson-Hilferty)."""
    k = np.asarray(dof, dtype=float)
    z = _normal_quantile(p)
    c = 2.0 / (9.0 * k)
    return k * np.maximum(1.0 - c + z * np.sqrt(c), 1e-6) ** 3


def _local_slope(tau_s: np.ndarray, adev: np.ndarray) -> np.ndarray:
    lt, la = np.log10(tau_s), np.log10(np.maximum(adev, 1e-300))
    slope = np.full(len(lt), np.nan)
    for i in range(len(lt)):
        sel = np.abs(lt - lt[i]) <= _SLOPE_WINDOW_DECADES + 1e-12
        if sel.sum() < 2:  # sparse grid: the two neighbours
            sel = np.zeros(len(lt), bool)
            sel[max(i - 1, 0):i + 2] = True
        x = lt[sel] - lt[sel].mean()
        slope[i] = float(np.dot(x, la[sel] - la[sel].mean()) / np.dot(x, x)) if np.dot(x, x) > 0 else np.nan
    return slope


def allan_deviation(rate: np.ndarray, sample_period_s: float, m: np.ndarray | None = None, *,
                    confidence: float = ONE_SIGMA_CONFIDENCE,
                    progress: Callable[[float], None] | None = None) -> AllanCurve:
    """Overlapping Allan deviation of uniformly sampled rate data (``allantools.oadev``, freq data).

    ``rate`` (N,) in any unit, ``sample_period_s`` the sampling period T in s, ``m`` the cluster sizes
    (default :func:`cluster_sizes`). ``progress(fraction)`` is called as the clusters are done.
    """
    y = np.asarray(rate, dtype=float).reshape(-1)
    if not (isinstance(sample_period_s, int | float) and math.isfinite(sample_period_s) and sample_period_s > 0):
        raise ValueError(f"sample_period_s must be a finite period > 0 in s, got {sample_period_s!r}")
    if not np.all(np.isfinite(y)):
        raise ValueError("the rate samples must all be finite (cut the record around bad samples first)")
    n = len(y)
    m = cluster_sizes(n) if m is None else np.asarray(m, dtype=np.int64)
    if np.any(m < 1) or np.any(2 * m >= n + 1):
        raise ValueError(f"cluster sizes must be 1 <= m < (N+1)/2 = {(n + 1) / 2}, got {m.min()}..{m.max()}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be between 0 and 1, got {confidence!r}")
    # Integrate to phase with the mean removed: the mean is a linear phase that the second
    # difference cancels exactly, and removing it keeps the cumulative sum small (no cancellation).
    x = np.concatenate([[0.0], np.cumsum(y - y.mean())]) * sample_period_s
    avar = np.empty(len(m))
    for i, mi in enumerate(m):
        d = x[2 * mi:] - 2.0 * x[mi:-mi] + x[:-2 * mi]
        tau = mi * sample_period_s
        avar[i] = np.dot(d, d) / (2.0 * tau**2 * len(d))
        if progress is not None:
            progress((i + 1) / len(m))
    tau_s = m * sample_period_s
    adev = np.sqrt(avar)
    slope = _local_slope(tau_s, adev)
    # The noise type behind each point, from its slope: adev ~ tau^((-alpha-1)/2) for FM noises.
    alpha = np.clip(np.round(-2.0 * np.nan_to_num(slope, nan=-0.5) - 1.0), -2, 2)
    edf = edf_overlapping(n + 1, m, alpha)
    p_low = (1.0 - confidence) / 2.0
    ci_low = adev * np.sqrt(edf / chi2_quantile(1.0 - p_low, edf))
    ci_high = adev * np.sqrt(edf / chi2_quantile(p_low, edf))
    return AllanCurve(tau_s=tau_s, adev=adev, clusters=n // m, edf=edf, ci_low=ci_low, ci_high=ci_high,
                      slope=slope, confidence=confidence, n_samples=n, sample_period_s=float(sample_period_s))


def _term(curve: AllanCurve, i: int, scale: np.ndarray, upper: bool, note: str) -> NoiseTerm:
    return NoiseTerm(value=float(curve.adev[i] * scale[i]), ci_low=float(curve.ci_low[i] * scale[i]),
                     ci_high=float(curve.ci_high[i] * scale[i]), tau_s=float(curve.tau_s[i]),
                     upper_bound=upper, note=note)


def _missing(note: str) -> NoiseTerm:
    return NoiseTerm(math.nan, math.nan, math.nan, math.nan, True, note)


def _contiguous_run(mask: np.ndarray, index: int) -> np.ndarray:
    lo = hi = index
    while lo > 0 and mask[lo - 1]:
        lo -= 1
    while hi < len(mask) - 1 and mask[hi + 1]:
        hi += 1
    return np.arange(lo, hi + 1)


def _region_mean(curve: AllanCurve, region: np.ndarray, scale: np.ndarray) -> tuple[float, float, float]:
    """The coefficient through a region of the curve, and its interval.

    Each point gives ``adev * scale``; they are averaged in log, weighted by their degrees of freedom.
    Neighbouring points share most of their data, so the interval is not narrowed by averaging:
    it is that of a point with the region's edf-weighted mean degrees of freedom.
    """
    w = curve.edf[region]
    value = float(np.exp(np.sum(w * np.log(curve.adev[region] * scale[region])) / np.sum(w)))
    edf = float(np.sum(w * w) / np.sum(w))
    p_low = (1.0 - curve.confidence) / 2.0
    ci_low = value * math.sqrt(edf / float(chi2_quantile(1.0 - p_low, edf)))
    ci_high = value * math.sqrt(edf / float(chi2_quantile(p_low, edf)))
    return value, ci_low, ci_high


def _white_term(curve: AllanCurve, use: np.ndarray) -> NoiseTerm:
    """``N``: the -1/2 line ``N / sqrt(tau)`` through the white region, read at tau = 1 s.

    The white region is the run of points whose slope is within 0.08 of -1/2 (the run with the
    most degrees of freedom): shorter clusters are flattened by the sensor's anti-alias filter or quantisation,
    longer ones lifted by the bias instability. Within it each point gives ``adev sqrt(tau)``,
    averaged by :func:`_region_mean`.
    """
    scale = np.sqrt(curve.tau_s)
    idx = np.flatnonzero(use & np.isfinite(curve.slope))
    if len(idx) == 0:
        return _missing("no Allan-deviation point with enough clusters")
    in_region = use & (curve.slope <= -0.5 + _WHITE_SLOPE_TOLERANCE)
    if not in_region.any():
        # Every -1/2 line lies below the curve: the lowest one through a usable point bounds N.
        i = idx[np.argmin(curve.adev[idx] * scale[idx])]
        return _term(curve, i, scale, True,
                     f"no -1/2 slope in the curve (steepest {np.min(curve.slope[idx]):+.2f}): white noise is not "
                     "the dominant short-term noise, the value is an upper bound")
    # Of the runs of -1/2 points, the one that holds the most degrees of freedom: the long-tau end
    # of the curve has so few clusters that its slope wanders through -1/2 by chance.
    runs = [_contiguous_run(in_region, i) for i in np.flatnonzero(in_region)]
    region = max(runs, key=lambda r: float(np.sum(curve.edf[r])))
    value, ci_low, ci_high = _region_mean(curve, region, scale)
    return NoiseTerm(value=value, ci_low=ci_low, ci_high=ci_high, tau_s=1.0, upper_bound=False,
                     note=f"-1/2 region {curve.tau_s[region[0]]:.3g}..{curve.tau_s[region[-1]]:.3g} s")


def _smoothed(curve: AllanCurve) -> np.ndarray:
    """The curve averaged in log over the +-0.15-decade slope window (edf-weighted): the long-tau
    points scatter by tens of percent, and the lowest raw point is mostly the luckiest one."""
    lt, la = np.log10(curve.tau_s), np.log(curve.adev)
    out = np.empty(len(lt))
    for i in range(len(lt)):
        sel = np.abs(lt - lt[i]) <= _SLOPE_WINDOW_DECADES + 1e-12
        w = curve.edf[sel]
        out[i] = np.exp(np.sum(w * la[sel]) / np.sum(w))
    return out


def _bias_instability_term(curve: AllanCurve, use: np.ndarray, white: NoiseTerm) -> NoiseTerm:
    """``B``: the flat minimum of the (smoothed) curve / 0.664.

    An upper bound when the minimum is not a floor: when the white noise alone explains 30 % or
    more of the Allan variance there (the record ends before the curve flattens; the floor read
    would be 20 % high or more).
    """
    idx = np.flatnonzero(use)
    if len(idx) == 0:
        return _missing("no Allan-deviation point with enough clusters")
    smooth = _smoothed(curve)
    i = idx[np.argmin(smooth[idx])]
    # The floor: the usable points around the minimum within 15 % of it, averaged in log.
    flat = np.zeros(len(curve.tau_s), bool)
    flat[idx] = smooth[idx] <= (1.0 + _FLOOR_TOLERANCE) * smooth[i]
    region = _contiguous_run(flat, i)
    w = curve.edf[region]
    floor = float(np.exp(np.sum(w * np.log(curve.adev[region])) / np.sum(w)))
    scale = np.full(len(curve.tau_s), floor / curve.adev[i] / BIAS_INSTABILITY_FACTOR)
    if white.identified:
        not_flat = (white.value**2 / curve.tau_s[i]) / smooth[i] ** 2 >= _WHITE_SHARE_AT_FLOOR
    else:
        not_flat = bool(i >= idx[-2] and curve.slope[i] < -0.15) if len(idx) > 1 else True
    if not_flat:
        return _term(curve, i, scale, True,
                     f"the Allan deviation has not flattened by the longest usable tau = {curve.tau_s[idx[-1]]:.3g} s "
                     f"(a record of {curve.duration_s:.0f} s, read where {BIAS_INSTABILITY_MIN_CLUSTERS}+ clusters "
                     "remain; white noise is still 30 %+ of the variance at its minimum): the value is an upper "
                     f"bound; the floor needs a record >= {BIAS_INSTABILITY_MIN_CLUSTERS}x the tau where it starts")
    return _term(curve, i, scale, False, f"flat minimum at tau = {curve.tau_s[i]:.3g} s")


def _random_walk_term(curve: AllanCurve, use: np.ndarray) -> NoiseTerm:
    """``K``: the +1/2 line ``K sqrt(tau / 3)`` through the rising end, read at tau = 3 s."""
    scale = np.sqrt(3.0 / curve.tau_s)
    idx = np.flatnonzero(use & np.isfinite(curve.slope))
    if len(idx) == 0:
        return _missing("no Allan-deviation point with enough clusters")
    rising = use & (curve.slope >= 0.5 - _RANDOM_WALK_SLOPE_TOLERANCE)
    # Of the runs of +1/2 points (3 or more), the one with the most degrees of freedom, provided the
    # curve really rises there (by 25 % above its minimum): few clusters make slopes wander.
    floor = float(np.min(curve.adev[idx]))
    runs = [r for r in (_contiguous_run(rising, i) for i in np.flatnonzero(rising))
            if len(r) >= 3 and curve.adev[r[-1]] >= 1.25 * floor]
    if runs:
        region = max(runs, key=lambda r: float(np.sum(curve.edf[r])))
        value, ci_low, ci_high = _region_mean(curve, region, scale)
        return NoiseTerm(value=value, ci_low=ci_low, ci_high=ci_high, tau_s=3.0, upper_bound=False,
                         note=f"+1/2 region {curve.tau_s[region[0]]:.3g}..{curve.tau_s[region[-1]]:.3g} s")
    # Every +1/2 line lies below the curve: the lowest one through a usable point bounds K.
    last = idx[-1]
    i = idx[np.argmin(curve.adev[idx] * scale[idx])]
    return _term(curve, i, scale, True,
                 f"no +1/2 slope up to the longest usable tau = {curve.tau_s[last]:.3g} s "
                 f"(a record of {curve.duration_s:.0f} s): the value is an upper bound")


def identify_axis_noise(rate: np.ndarray, sample_period_s: float, *, confidence: float = ONE_SIGMA_CONFIDENCE,
                        progress: Callable[[float], None] | None = None) -> AxisNoise:
    """White noise, bias instability and random walk of one axis of a static record.

    ``rate`` (N,) uniformly sampled at ``sample_period_s``: gyro rad/s or accelerometer m/s^2.
    Points with fewer than :data:`MIN_RELIABLE_CLUSTERS` independent clusters are not read.
    """
    y = np.asarray(rate, dtype=float).reshape(-1)
    curve = allan_deviation(y, sample_period_s, confidence=confidence, progress=progress)
    use = curve.reliable
    white = _white_term(curve, use)
    return AxisNoise(white=white, bias_instability=_bias_instability_term(
        curve, curve.clusters >= BIAS_INSTABILITY_MIN_CLUSTERS, white),
                     random_walk=_random_walk_term(curve, use), curve=curve, mean=float(y.mean()))
