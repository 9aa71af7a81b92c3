"""Synthetic IMU records with a known truth, for the theory tests (seeded, exact kinematics)."""

from __future__ import annotations

import math

import numpy as np

from gyrovert.estimator import STANDARD_GRAVITY_M_S2, quaternion

G = STANDARD_GRAVITY_M_S2


def specific_force_frd(q: np.ndarray, accel_ned_m_s2=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Specific force in body FRD for attitudes q (N, 4): f = R^T (a - g_ned), g_ned = (0, 0, g)."""
    f_ned = np.asarray(accel_ned_m_s2, float) - np.array([0.0, 0.0, G])
    f_ned = np.broadcast_to(f_ned, q.shape[:-1] + (3,))
    return quaternion.rotate_array(quaternion.conjugate_array(q), f_ned)


def static_record(duration_s: float, rate_hz: float, *, accel_vrw: float = 0.0, gyro_arw: float = 0.0,
                  roll_rad: float = 0.0, pitch_rad: float = 0.0, gyro_bias=(0.0, 0.0, 0.0), seed: int = 0):
    """A still sensor with white noise: VRW in m/s/sqrt(s), ARW in rad/sqrt(s)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    dt = 1.0 / rate_hz
    t = np.arange(n) * dt
    q = np.tile(quaternion.from_euler(roll_rad, pitch_rad, 0.0), (n, 1))
    accel = specific_force_frd(q) + rng.standard_normal((n, 3)) * accel_vrw / np.sqrt(dt)
    gyro = np.asarray(gyro_bias, float) + rng.standard_normal((n, 3)) * gyro_arw / np.sqrt(dt)
    return t, gyro, accel, q


def piecewise_rate_motion(segments, rate_hz: float, *, jitter: float = 0.0, seed: int = 0,
                          q0=(1.0, 0.0, 0.0, 0.0)):
    """Body rates constant over each segment ``(duration_s, p, q, r)``; the gyro reads them exactly,
    the accelerometer reads exactly the rotated gravity, the truth is integrated exactly.

    Sample ``k`` carries the rate held over ``(t[k-1], t[k]]``. ``jitter`` is a fraction of the
    nominal period by which each period varies (irregular timestamps).
    """
    rng = np.random.default_rng(seed)
    nominal = 1.0 / rate_hz
    rates = []
    for duration, p, q, r in segments:
        rates += [(p, q, r)] * int(round(duration * rate_hz))
    n = len(rates) + 1
    periods = nominal * (1.0 + jitter * rng.uniform(-1.0, 1.0, n - 1))
    t = np.concatenate([[0.0], np.cumsum(periods)])
    gyro = np.vstack([[rates[0]], np.asarray(rates, float)])
    qs = np.empty((n, 4))
    qs[0] = q0
    for k in range(1, n):
        d = quaternion.rotation_vector_to_quat(*(gyro[k] * (t[k] - t[k - 1])))
        qs[k] = quaternion.normalize(*quaternion.multiply(*qs[k - 1], *d))
    return t, gyro, specific_force_frd(qs), qs


def coordinated_turn(bank_rad: float, airspeed_m_s: float, rate_hz: float, *, level_s: float = 10.0,
                     roll_s: float = 3.0, hold_s: float = 30.0, seed: int = 0, noise: bool = False):
    """Level flight, a roll into a coordinated turn at ``bank_rad``, a long hold, the roll out, level again.

    Pitch 0, no sideslip, no angle of attack: body x is along the velocity, so the airspeed is exactly
    the body-x speed. The yaw rate is ``g tan(phi) / V``; body rates come from consecutive attitudes (exact for
    the filter's integration) and the specific force from ``R^T (a - g)``. Returns
    ``t, gyro, accel, q_true, airspeed, vel_ned``.
    """
    dt = 1.0 / rate_hz
    total = 2 * level_s + 2 * roll_s + hold_s
    n = int(round(total * rate_hz)) + 1
    t = np.arange(n) * dt
    ramp_in = np.clip((t - level_s) / roll_s, 0.0, 1.0)
    ramp_out = np.clip((t - level_s - roll_s - hold_s) / roll_s, 0.0, 1.0)
    shape = lambda x: 0.5 - 0.5 * np.cos(np.pi * x)  # noqa: E731  smooth roll in and out
    roll = bank_rad * (shape(ramp_in) - shape(ramp_out))
    yaw_rate = G * np.tan(roll) / airspeed_m_s
    yaw = np.concatenate([[0.0], np.cumsum(0.5 * (yaw_rate[1:] + yaw_rate[:-1]) * dt)])
    q = quaternion.from_euler_array(roll, np.zeros(n), yaw)
    # body rate over (t[k-1], t[k]]: rotation vector of conj(q[k-1]) q[k], divided by dt
    dq = quaternion.multiply_array(quaternion.conjugate_array(q[:-1]), q[1:])
    dq = np.where(dq[:, :1] < 0, -dq, dq)
    half = np.arccos(np.clip(dq[:, 0], -1.0, 1.0))
    scale = np.where(half > 1e-12, 2.0 * half / np.maximum(np.sin(half), 1e-300), 2.0)
    gyro = np.vstack([[0.0, 0.0, 0.0], dq[:, 1:] * scale[:, None] / dt])
    vel = airspeed_m_s * np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(n)])
    acc = airspeed_m_s * yaw_rate[:, None] * np.column_stack([-np.sin(yaw), np.cos(yaw), np.zeros(n)])
    accel = specific_force_frd(q, acc)
    airspeed = np.full(n, float(airspeed_m_s))
    if noise:
        rng = np.random.default_rng(seed)
        gyro = gyro + rng.standard_normal(gyro.shape) * 5e-3
        accel = accel + rng.standard_normal(accel.shape) * 0.05
    return t, gyro, accel, q, airspeed, vel


def flicker_noise(n: int, rate_hz: float, bias_instability: float, rng: np.random.Generator) -> np.ndarray:
    """1/f rate noise whose Allan floor is ``0.664 B`` (IEEE Std 952 bias instability ``B``).

    IEEE Std 952's two-sided PSD ``B^2 / (2 pi f)`` is the one-sided ``S(f) = B^2 / (pi f)``, shaped
    here in the frequency domain: for ``X = rfft(x)``, ``E|X_k|^2 = S(f_k) n f_s / 2``.
    """
    f = np.fft.rfftfreq(n, 1.0 / rate_hz)
    s = np.zeros_like(f)
    s[1:] = bias_instability**2 / (np.pi * f[1:])
    amp = np.sqrt(s * n * rate_hz / 2.0)
    spec = amp * (rng.standard_normal(len(f)) + 1j * rng.standard_normal(len(f))) / np.sqrt(2.0)
    return np.fft.irfft(spec, n)


def noise_axis(n: int, rate_hz: float, rng: np.random.Generator, *, white: float = 0.0,
               bias_instability: float = 0.0, random_walk: float = 0.0, bias: float = 0.0) -> np.ndarray:
    """One sensor axis: constant ``bias`` + white noise of density ``white`` (ARW or VRW) +
    flicker of bias instability ``bias_instability`` + a bias random walk of density ``random_walk``
    (RRW, unit/s/sqrt(s): each step adds ``K sqrt(T)``)."""
    dt = 1.0 / rate_hz
    y = np.full(n, float(bias))
    if white:
        y += rng.standard_normal(n) * white / np.sqrt(dt)
    if bias_instability:
        y += flicker_noise(n, rate_hz, bias_instability, rng)
    if random_walk:
        y += np.cumsum(rng.standard_normal(n)) * random_walk * np.sqrt(dt)
    return y


def noisy_static_imu(duration_s: float, rate_hz: float, *, gyro: dict, accel: dict, seed: int = 0,
                     roll_rad: float = 0.0, pitch_rad: float = 0.0):
    """A still IMU whose every axis has the error terms of :func:`noise_axis` (``gyro`` and ``accel``
    are its keyword arguments, the same for the three axes). Returns ``t, gyro, accel, q``."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    t = np.arange(n) / rate_hz
    q = np.tile(quaternion.from_euler(roll_rad, pitch_rad, 0.0), (n, 1))
    g = np.column_stack([noise_axis(n, rate_hz, rng, **gyro) for _ in range(3)])
    a = specific_force_frd(q) + np.column_stack([noise_axis(n, rate_hz, rng, **accel) for _ in range(3)])
    return t, g, a, q


SWING = [  # (duration s, p, q, r rad/s): tilt swings through +-60 degrees with coupled rotation
    (1.0, 0.0, 0.0, 0.0),
    (1.0, math.radians(60), 0.0, 0.2),
    (2.0, -math.radians(60), math.radians(20), 0.5),
    (1.0, math.radians(60), -math.radians(40), -0.3),
    (1.5, 0.3, math.radians(40), 1.0),
    (1.5, -0.3, -math.radians(40), -1.0),
]
