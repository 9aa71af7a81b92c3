"""A seeded MEMS IMU error model: what a real gyro and accelerometer add to the simulator's truth.

Per axis, in this order (the way a MEMS part and its autopilot driver produce a sample):

1. scale-factor and misalignment errors: ``m = (I + S) (I + M) x``, ``S`` diagonal, ``M`` off-diagonal;
2. constant bias (drawn once per run), plus a slowly wandering bias (first-order Gauss-Markov with
   the datasheet's bias instability as its standard deviation and ``bias_tau_s`` correlation time);
3. white noise from the noise density (ARW / VRW): per-sample sigma = density * sqrt(rate);
4. optional vibration: a sinusoid at an engine / propeller frequency, mostly along body z;
5. range saturation (the full-scale range) and quantisation (one LSB).

Then the timing: the sensor samples on its own clock at ``rate_hz``; the timestamps the autopilot
attaches carry jitter (Gaussian, clipped to +-0.4 of a period so they stay ordered), and some
samples are dropped.

The noise figures are given in the datasheet's own units in :class:`Datasheet` and converted with
:mod:`gyrovert.estimator.tuning`, so a reader can check each number against the PDF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gyrovert.estimator import tuning
from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2

__all__ = ["Datasheet", "ImuErrorModel", "ImuRecord", "PRESETS", "preset", "simulate_imu"]


@dataclass(frozen=True)
class Datasheet:
    """An IMU part as its datasheet (and the autopilot's calibration) describes it, datasheet units.

    Tolerances are entered as 1-sigma values of the error that is left in the stream the autopilot
    sends (after its calibration, when the preset says so); each preset names its sources.
    """

    name: str
    description: str
    gyro_noise_mdps_sqrt_hz: float
    """Gyro rate noise density, mdps/sqrt(Hz) (= ARW)."""
    accel_noise_ug_sqrt_hz: float
    """Accelerometer noise density, ug/sqrt(Hz) (= VRW)."""
    gyro_bias_dps: float
    """Residual constant gyro bias, 1 sigma per axis, deg/s."""
    accel_bias_mg: float
    """Residual constant accelerometer bias, 1 sigma per axis, mg (costs atan(b/g) of tilt)."""
    gyro_bias_instability_deg_h: float
    """In-run bias instability, deg/h (Gauss-Markov sigma)."""
    accel_bias_instability_ug: float
    """In-run bias instability, ug."""
    gyro_scale_pct: float
    accel_scale_pct: float
    gyro_misalignment_pct: float
    """Cross-axis sensitivity, % (1 % = 0.01 rad of misalignment)."""
    accel_misalignment_pct: float
    gyro_range_dps: float
    accel_range_g: float
    gyro_lsb_per_dps: float
    accel_lsb_per_g: float

    def to_model(self, **overrides: object) -> ImuErrorModel:
        """The SI error model, converted with :mod:`gyrovert.estimator.tuning`."""
        g0 = STANDARD_GRAVITY_M_S2
        model = ImuErrorModel(
            name=self.name,
            gyro_arw_rad_sqrt_s=tuning.arw_from_deg_s_per_sqrt_hz(self.gyro_noise_mdps_sqrt_hz / 1000.0),
            accel_vrw_m_s_sqrt_s=tuning.vrw_from_ug_per_sqrt_hz(self.accel_noise_ug_sqrt_hz),
            gyro_bias_rad_s=math.radians(self.gyro_bias_dps),
            accel_bias_m_s2=tuning.accel_from_mg(self.accel_bias_mg),
            gyro_bias_instability_rad_s=tuning.rate_from_deg_per_h(self.gyro_bias_instability_deg_h),
            accel_bias_instability_m_s2=tuning.accel_from_mg(self.accel_bias_instability_ug / 1000.0),
            gyro_scale_error=self.gyro_scale_pct / 100.0,
            accel_scale_error=self.accel_scale_pct / 100.0,
            gyro_misalignment_rad=self.gyro_misalignment_pct / 100.0,
            accel_misalignment_rad=self.accel_misalignment_pct / 100.0,
            gyro_range_rad_s=math.radians(self.gyro_range_dps),
            accel_range_m_s2=self.accel_range_g * g0,
            gyro_lsb_rad_s=math.radians(1.0 / self.gyro_lsb_per_dps),
            accel_lsb_m_s2=g0 / self.accel_lsb_per_g,
        )
        return replace(model, **overrides) if overrides else model


@dataclass(frozen=True)
class ImuErrorModel:
    """The error model in SI units; 0 turns a term off. Build one from a :class:`Datasheet` preset."""

    name: str = "ideal"
    gyro_arw_rad_sqrt_s: float = 0.0
    accel_vrw_m_s_sqrt_s: float = 0.0
    gyro_bias_rad_s: float = 0.0
    accel_bias_m_s2: float = 0.0
    gyro_bias_instability_rad_s: float = 0.0
    accel_bias_instability_m_s2: float = 0.0
    bias_tau_s: float = 100.0
    """Correlation time of the wandering bias, s."""
    gyro_scale_error: float = 0.0
    accel_scale_error: float = 0.0
    gyro_misalignment_rad: float = 0.0
    accel_misalignment_rad: float = 0.0
    gyro_range_rad_s: float = math.inf
    accel_range_m_s2: float = math.inf
    gyro_lsb_rad_s: float = 0.0
    accel_lsb_m_s2: float = 0.0
    vibration_m_s2: float = 0.0
    """Vibration amplitude along body z (x and y get a third of it), m/s^2; 0: off."""
    vibration_hz: float = 0.0
    vibration_gyro_rad_s: float = 0.0
    """Vibration amplitude seen by the gyro (rocking), rad/s."""
    timestamp_jitter_s: float = 20e-6
    """1-sigma jitter of the timestamps the autopilot attaches, s."""
    drop_probability: float = 0.001
    """Probability that a sample never reaches the estimator."""

    def __post_init__(self) -> None:
        for name in ("gyro_arw_rad_sqrt_s", "accel_vrw_m_s_sqrt_s", "gyro_bias_rad_s", "accel_bias_m_s2",
                     "gyro_bias_instability_rad_s", "accel_bias_instability_m_s2", "gyro_scale_error",
                     "accel_scale_error", "gyro_misalignment_rad", "accel_misalignment_rad", "gyro_lsb_rad_s",
                     "accel_lsb_m_s2", "vibration_m_s2", "vibration_hz", "vibration_gyro_rad_s",
                     "timestamp_jitter_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("gyro_range_rad_s", "accel_range_m_s2", "bias_tau_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0.0):
                raise ValueError(f"{name} must be > 0 (inf: unlimited), got {v!r}")
        if not (0.0 <= self.drop_probability < 0.5):
            raise ValueError(f"drop_probability must be in [0, 0.5), got {self.drop_probability!r}")


# ---- presets ---------------------------------------------------------------------------------
# Sources: TDK InvenSense ICM-42688-P datasheet DS-000347 (noise 2.8 mdps/sqrt(Hz), 70 ug/sqrt(Hz);
# +-2000 dps at 16.4 LSB/dps, +-16 g at 2048 LSB/g; sensitivity tolerance +-0.5 %, cross-axis +-1 %;
# offsets +-0.5 dps, +-20 mg before calibration). Bosch BMI088 datasheet BST-BMI088-DS001 (gyro
# 0.014 dps/sqrt(Hz), bias stability 2 deg/h; accel 175 ug/sqrt(Hz) at +-24 g, 1365 LSB/g; offsets
# +-1 dps, +-20 mg). Analog Devices ADIS16470 datasheet (ARW 0.34 deg/sqrt(h) = 5.7 mdps/sqrt(Hz),
# in-run bias stability 8 deg/h; VRW 0.037 m/s/sqrt(h) = 63 ug/sqrt(Hz), 13 ug; +-2000 dps at
# 10 LSB/dps and +-40 g at 800 LSB/g in 16-bit output; factory-calibrated alignment +-0.25 deg).
# "calibrated" is the part as an autopilot streams it: gyro offset removed at boot (residual from
# temperature drift), accelerometer offset/scale from the six-position calibration (a few mg left).
# Bias instabilities that the consumer datasheets do not give are typical values of their class.

PRESETS: dict[str, Datasheet] = {
    "icm42688": Datasheet(
        name="icm42688", description="consumer MEMS (TDK ICM-42688-P), after the autopilot's calibration",
        gyro_noise_mdps_sqrt_hz=2.8, accel_noise_ug_sqrt_hz=70.0,
        gyro_bias_dps=0.05, accel_bias_mg=3.0,
        gyro_bias_instability_deg_h=5.0, accel_bias_instability_ug=50.0,
        gyro_scale_pct=0.5, accel_scale_pct=0.2, gyro_misalignment_pct=0.5, accel_misalignment_pct=0.3,
        gyro_range_dps=2000.0, accel_range_g=16.0, gyro_lsb_per_dps=16.4, accel_lsb_per_g=2048.0),
    "bmi088": Datasheet(
        name="bmi088", description="consumer MEMS (Bosch BMI088), after the autopilot's calibration",
        gyro_noise_mdps_sqrt_hz=14.0, accel_noise_ug_sqrt_hz=175.0,
        gyro_bias_dps=0.05, accel_bias_mg=3.0,
        gyro_bias_instability_deg_h=2.0, accel_bias_instability_ug=50.0,
        gyro_scale_pct=0.5, accel_scale_pct=0.2, gyro_misalignment_pct=0.5, accel_misalignment_pct=0.3,
        gyro_range_dps=2000.0, accel_range_g=24.0, gyro_lsb_per_dps=16.384, accel_lsb_per_g=1365.0),
    "adis16470": Datasheet(
        name="adis16470", description="tactical MEMS (Analog Devices ADIS16470), factory calibrated",
        gyro_noise_mdps_sqrt_hz=5.7, accel_noise_ug_sqrt_hz=63.0,
        gyro_bias_dps=0.01, accel_bias_mg=1.0,
        gyro_bias_instability_deg_h=8.0, accel_bias_instability_ug=13.0,
        gyro_scale_pct=0.1, accel_scale_pct=0.1, gyro_misalignment_pct=0.2, accel_misalignment_pct=0.2,
        gyro_range_dps=2000.0, accel_range_g=40.0, gyro_lsb_per_dps=10.0, accel_lsb_per_g=800.0),
    "uncalibrated": Datasheet(
        name="uncalibrated", description="ICM-42688-P as it leaves the factory: no gyro or accelerometer calibration",
        gyro_noise_mdps_sqrt_hz=2.8, accel_noise_ug_sqrt_hz=70.0,
        gyro_bias_dps=0.25, accel_bias_mg=10.0,
        gyro_bias_instability_deg_h=5.0, accel_bias_instability_ug=50.0,
        gyro_scale_pct=0.5, accel_scale_pct=0.5, gyro_misalignment_pct=1.0, accel_misalignment_pct=1.0,
        gyro_range_dps=2000.0, accel_range_g=16.0, gyro_lsb_per_dps=16.4, accel_lsb_per_g=2048.0),
}


def preset(name: str, **overrides: object) -> ImuErrorModel:
    """The SI model of a named preset (``icm42688``, ``bmi088``, ``adis16470``, ``uncalibrated``)."""
    if name not in PRESETS:
        raise ValueError(f"unknown IMU preset {name!r}; expected one of {', '.join(PRESETS)}")
    return PRESETS[name].to_model(**overrides)


@dataclass(frozen=True)
class ImuRecord:
    """The measured IMU stream and the error terms drawn for it (for scoring and tests)."""

    t_s: np.ndarray
    """(M,) timestamps as the autopilot reports them (jittered; dropped samples removed)."""
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    kept: np.ndarray
    """(N,) bool: which of the truth samples survived (``t_s`` = jittered ``t_true[kept]``)."""
    gyro_bias_rad_s: np.ndarray
    """(3,) constant gyro bias drawn for this run."""
    accel_bias_m_s2: np.ndarray
    """(3,) constant accelerometer bias drawn for this run."""
    saturated_samples: int
    accel_matrix: np.ndarray | None = None
    """(3, 3) scale-factor and misalignment matrix drawn for the accelerometer: it reads ``accel_matrix f + bias``."""


def _gauss_markov(rng: np.random.Generator, n: int, dt: float, sigma: float, tau: float) -> np.ndarray:
    """(n, 3) first-order Gauss-Markov process, computed on a 0.1-s grid and interpolated (it is slow)."""
    if sigma == 0.0 or n == 0:
        return np.zeros((n, 3))
    step = max(1, int(round(0.1 / dt)))
    m = n // step + 2
    a = math.exp(-step * dt / tau)
    w = rng.normal(0.0, sigma * math.sqrt(1.0 - a * a), size=(m, 3))
    x = np.empty((m, 3))
    x[0] = rng.normal(0.0, sigma, 3)  # stationary from the start
    for k in range(1, m):
        x[k] = a * x[k - 1] + w[k]
    grid = np.arange(m) * step
    idx = np.arange(n)
    return np.column_stack([np.interp(idx, grid, x[:, j]) for j in range(3)])


def _error_matrix(rng: np.random.Generator, scale: float, misalignment: float) -> np.ndarray:
    s = np.diag(rng.normal(0.0, scale, 3)) if scale else np.zeros((3, 3))
    m = rng.normal(0.0, misalignment, (3, 3)) if misalignment else np.zeros((3, 3))
    np.fill_diagonal(m, 0.0)
    return (np.eye(3) + s) @ (np.eye(3) + m)


def _quantise(x: np.ndarray, lsb: float) -> np.ndarray:
    return np.round(x / lsb) * lsb if lsb > 0.0 else x


def simulate_imu(t_true_s: np.ndarray, gyro_true_rad_s: np.ndarray, specific_force_true_m_s2: np.ndarray,
                 model: ImuErrorModel, seed: int) -> ImuRecord:
    """Turn the simulator's truth (sampled every 1/rate) into what the autopilot streams.

    ``t_true_s`` (N,) must be evenly spaced (the sensor's own clock); the other two are (N, 3),
    body FRD, rad/s and m/s^2. Same seed, same stream.
    """
    t = np.asarray(t_true_s, dtype=float)
    w = np.asarray(gyro_true_rad_s, dtype=float)
    f = np.asarray(specific_force_true_m_s2, dtype=float)
    n = len(t)
    if w.shape != (n, 3) or f.shape != (n, 3):
        raise ValueError(f"expected (N,) times and (N, 3) gyro / specific force, got {t.shape}, {w.shape}, {f.shape}")
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    rng = np.random.default_rng(seed)

    bg = rng.normal(0.0, model.gyro_bias_rad_s, 3)
    ba = rng.normal(0.0, model.accel_bias_m_s2, 3)
    tg = _error_matrix(rng, model.gyro_scale_error, model.gyro_misalignment_rad)
    ta = _error_matrix(rng, model.accel_scale_error, model.accel_misalignment_rad)
    drift_g = _gauss_markov(rng, n, dt, model.gyro_bias_instability_rad_s, model.bias_tau_s)
    drift_a = _gauss_markov(rng, n, dt, model.accel_bias_instability_m_s2, model.bias_tau_s)
    noise_g = rng.normal(0.0, 1.0, (n, 3)) * (model.gyro_arw_rad_sqrt_s / math.sqrt(dt))
    noise_a = rng.normal(0.0, 1.0, (n, 3)) * (model.accel_vrw_m_s_sqrt_s / math.sqrt(dt))

    gyro = w @ tg.T + bg + drift_g + noise_g
    accel = f @ ta.T + ba + drift_a + noise_a
    if model.vibration_hz > 0.0 and (model.vibration_m_s2 > 0.0 or model.vibration_gyro_rad_s > 0.0):
        phase = rng.uniform(0.0, 2.0 * math.pi, 3)
        s = np.sin(2.0 * math.pi * model.vibration_hz * t[:, None] + phase)
        accel += s * (model.vibration_m_s2 * np.array([1 / 3, 1 / 3, 1.0]))
        gyro += s[:, ::-1] * (model.vibration_gyro_rad_s * np.array([1.0, 1.0, 1 / 3]))

    sat = (np.abs(gyro) > model.gyro_range_rad_s).any(axis=1) | (np.abs(accel) > model.accel_range_m_s2).any(axis=1)
    gyro = _quantise(np.clip(gyro, -model.gyro_range_rad_s, model.gyro_range_rad_s), model.gyro_lsb_rad_s)
    accel = _quantise(np.clip(accel, -model.accel_range_m_s2, model.accel_range_m_s2), model.accel_lsb_m_s2)

    jitter = np.clip(rng.normal(0.0, model.timestamp_jitter_s, n), -0.4 * dt, 0.4 * dt) \
        if model.timestamp_jitter_s > 0 else np.zeros(n)
    kept = rng.random(n) >= model.drop_probability
    kept[0] = True
    return ImuRecord(t_s=(t + jitter)[kept], gyro_rad_s=gyro[kept], accel_m_s2=accel[kept], kept=kept,
                     gyro_bias_rad_s=bg, accel_bias_m_s2=ba, saturated_samples=int(sat.sum()), accel_matrix=ta)
