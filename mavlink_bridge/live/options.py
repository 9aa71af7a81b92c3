"""The options of ``gyrovert bridge``, declared once: the CLI flags and the TOML keys come from here.

Kept apart from :mod:`gyrovert.mavlink_bridge.live.bridge` so that building the command line does not import pymavlink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import decode

__all__ = ["BridgeOptions"]


@dataclass(frozen=True)
class BridgeOptions:
    """Every option of ``gyrovert bridge`` (the TOML config file uses the same names)."""

    connect: str
    """pymavlink URL of the autopilot link, e.g. ``udpin:0.0.0.0:14550``."""
    baud: int = 115200
    """Serial baud rate (serial devices only)."""
    autopilot: str = "auto"
    """Unit profile and IMU message: ``auto`` (from the autopilot's HEARTBEAT: ArduPilot RAW_IMU in milli-units,
    PX4 HIGHRES_IMU, anything else ``generic``: HIGHRES_IMU), or force ``ardupilot``, ``px4`` or ``generic``."""
    imu_message: str = ""
    """IMU message to use (HIGHRES_IMU, RAW_IMU, SCALED_IMU, SCALED_IMU2, SCALED_IMU3); empty: the profile's."""
    imu_id: int = 0
    """Which IMU (RAW_IMU/HIGHRES_IMU ``id``; SCALED_IMU2 is 1, SCALED_IMU3 is 2)."""
    imu_rate_hz: float = 200.0
    """IMU rate to request (Hz); stepped down by 0.8 while the autopilot denies it."""
    aiding_rate_hz: float = 10.0
    """Rate to request VFR_HUD and GLOBAL_POSITION_INT at (Hz); 0: do not request them."""
    attitude_rate_hz: float = 50.0
    """ATTITUDE / ATTITUDE_QUATERNION output rate in Hz of sensor time; 0: one per IMU sample."""
    diagnostics_rate_hz: float = 1.0
    """NAMED_VALUE_FLOAT diagnostics rate (Hz); 0: none."""
    status_interval_s: float = 5.0
    """Seconds between status lines; 0: none."""
    autopilot_sysid: int = 0
    """Accept only this system id as the autopilot (0: the first autopilot heartbeat)."""
    autopilot_compid: int = 0
    """Accept only this component id as the autopilot (0: the first autopilot heartbeat)."""
    link_timeout_s: float = 3.0
    """Autopilot silent this long: reported lost; over UDP its new address may then be learned."""
    raw_accel_scale: float = 0.0
    """RAW_IMU accelerometer unit in m/s^2 per count (0: the profile's)."""
    raw_gyro_scale: float = 0.0
    """RAW_IMU gyro unit in rad/s per count (0: the profile's)."""
    signing_key_file: str = ""
    """MAVLink 2 signing key file: 64 hex characters, or a passphrase (key = SHA-256)."""
    require_signing: bool = False
    """Drop (and count) unsigned and badly signed input."""
    duration_s: float = 0.0
    """Stop after this many seconds (0: run until SIGINT/SIGTERM)."""
    stats_file: str = ""
    """Write the counters as JSON here at every status line and at exit."""
    log_format: str = "text"
    """``text`` or ``json`` log lines on stderr."""
    mag: str = "auto"
    """Heading from the magnetometer in the IMU message: ``auto`` (when it carries one), ``on`` (and warn when it
    does not), ``off`` (yaw from the gyro and GNSS velocity only)."""
    declination: str = "wmm"
    """Magnetic declination: ``wmm`` (the World Magnetic Model at the first GLOBAL_POSITION_INT fix, needs
    pygeomag; 0 until then) or a number in degrees east."""
    kernel: str = "python"
    """Estimator kernel: ``python`` (50 MiB, ready in about a second, the same CPU as numba at these rates:
    benchmarks/bridge_cost.py) or ``numba`` (the compiled kernel of the fast extra: about 170 MiB, seconds to
    load, lower latency at 1 kHz); GYROVERT_PURE_PYTHON=1 forces python."""

    def __post_init__(self) -> None:
        if self.autopilot != "auto" and self.autopilot not in decode.PROFILES:
            raise ValueError(f"autopilot must be one of auto, {', '.join(decode.PROFILES)}, got {self.autopilot!r}")
        if self.imu_message and self.imu_message not in decode.IMU_MESSAGES:
            raise ValueError(f"imu_message must be one of {', '.join(decode.IMU_MESSAGES)}, got {self.imu_message!r}")
        for name in ("imu_rate_hz",):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a rate > 0 in Hz, got {v!r}")
        for name in ("aiding_rate_hz", "attitude_rate_hz", "diagnostics_rate_hz", "status_interval_s",
                     "duration_s", "raw_accel_scale", "raw_gyro_scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (math.isfinite(self.link_timeout_s) and self.link_timeout_s > 0):
            raise ValueError(f"link_timeout_s must be > 0 s, got {self.link_timeout_s!r}")
        for name in ("autopilot_sysid", "autopilot_compid", "imu_id"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 0 <= v <= 255):
                raise ValueError(f"{name} must be an integer 0..255, got {v!r}")
        if self.mag not in ("auto", "on", "off"):
            raise ValueError(f"mag must be 'auto', 'on' or 'off', got {self.mag!r}")
        if self.declination != "wmm":
            try:
                d = float(self.declination)
            except ValueError:
                d = math.nan
            if not (math.isfinite(d) and abs(d) <= 180.0):
                raise ValueError(f"declination must be 'wmm' or degrees east in [-180, 180], got {self.declination!r}")
        if self.kernel not in ("python", "numba"):
            raise ValueError(f"kernel must be 'python' or 'numba', got {self.kernel!r}")
        if self.log_format not in ("text", "json"):
            raise ValueError(f"log_format must be 'text' or 'json', got {self.log_format!r}")

    @property
    def profile(self) -> decode.UnitProfile:
        """The forced profile (``ardupilot`` while ``auto`` has not heard a heartbeat yet)."""
        return self.profile_for("ardupilot" if self.autopilot == "auto" else self.autopilot)

    def profile_for(self, name: str) -> decode.UnitProfile:
        """Profile ``name`` with the ``raw_*_scale`` overrides applied."""
        p = decode.PROFILES[name]
        if self.raw_accel_scale or self.raw_gyro_scale:
            p = decode.UnitProfile(p.name + "+custom", self.raw_accel_scale or p.raw_accel_m_s2_per_lsb,
                                   self.raw_gyro_scale or p.raw_gyro_rad_s_per_lsb, p.raw_mag_gauss_per_lsb,
                                   p.imu_message)
        return p

    @property
    def imu_message_name(self) -> str:
        return self.imu_message or self.profile.imu_message
