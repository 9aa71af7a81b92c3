"""PX4 ULog (``.ulg``) logs, read with pyulog (PX4's own parser), only the topics gyrovert needs.

Units as found in PX4 logs: ``sensor_combined.gyro_rad[0..2]`` rad/s, ``accelerometer_m_s2[0..2]``
m/s^2 body FRD (z ~ -9.8 at rest), ``timestamp`` us since boot; ``vehicle_attitude.q[0..3]`` body FRD ->
NED ``[w, x, y, z]``; ``vehicle_local_position.vx,vy,vz`` m/s NED (with validity flags);
``airspeed.true_airspeed_m_s`` m/s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..live.decode import VELOCITY_FROM_AUTOPILOT
from ..samples import ImuTable
from .common import LogFormatError, LogRead, ReadCounts, ReferenceAttitude, clean_imu, place_aiding

__all__ = ["read_ulog", "looks_like_ulog", "TOPICS"]

TOPICS = ["sensor_combined", "vehicle_attitude", "vehicle_local_position", "airspeed", "airspeed_validated",
          "vehicle_magnetometer", "sensor_mag", "vehicle_global_position"]
ULOG_MAGIC = b"ULog\x01\x12\x35"


def looks_like_ulog(head: bytes) -> bool:
    return head[:7] == ULOG_MAGIC


def _topic(ulog, name: str, multi_id: int = 0):
    for d in ulog.data_list:
        if d.name == name and d.multi_id == multi_id:
            return d.data
    return None


def read_ulog(path: str | Path, imu: int = 0) -> LogRead:
    """Read ``sensor_combined`` (instance ``imu``), ``vehicle_attitude`` and the aiding of a PX4 log."""
    from pyulog import ULog

    path = Path(path)
    counts = ReadCounts()
    try:
        ulog = ULog(str(path), TOPICS, disable_str_exceptions=True)
    except Exception as exc:  # pyulog raises bare Exceptions (and struct/index errors) on broken files
        raise LogFormatError(f"{path}: pyulog could not read this ULog file: {type(exc).__name__}: {exc}") from exc
    if getattr(ulog, "file_corruption", False):
        counts.skip("ULog corruption found by pyulog (it resynchronised past the damage)", 1)
    for d in ulog.dropouts if hasattr(ulog, "dropouts") else []:
        counts.skip("ms lost to logger dropouts", int(d.duration))
    instances = sorted(d.multi_id for d in ulog.data_list if d.name == "sensor_combined")
    sc = _topic(ulog, "sensor_combined", imu)
    if sc is None:
        raise LogFormatError(f"{path}: no sensor_combined instance {imu} in this ULog (instances: "
                             f"{instances or 'none'})")
    t = sc["timestamp"].astype(float) * 1e-6
    gyro = np.column_stack([sc[f"gyro_rad[{i}]"] for i in range(3)]).astype(float)
    accel = np.column_stack([sc[f"accelerometer_m_s2[{i}]"] for i in range(3)]).astype(float)
    counts.records["sensor_combined"] = len(t)
    t, gyro, accel = clean_imu(t, gyro, accel, counts)

    reference = None
    va = _topic(ulog, "vehicle_attitude")
    if va is not None:
        q = np.column_stack([va[f"q[{i}]"] for i in range(4)]).astype(float)
        q[q[:, 0] < 0] *= -1
        reference = ReferenceAttitude(va["timestamp"].astype(float) * 1e-6, q,
                                      "vehicle_attitude: PX4's attitude estimate (EKF2 or attitude_estimator_q)")
        counts.records["vehicle_attitude"] = len(q)
    vel = airspeed = None
    lp = _topic(ulog, "vehicle_local_position")
    if lp is not None and all(k in lp for k in ("vx", "vy", "vz")):
        v = np.column_stack([lp["vx"], lp["vy"], lp["vz"]]).astype(float)
        valid = np.ones(len(v), bool)
        for flag in ("v_xy_valid", "v_z_valid"):
            if flag in lp:
                valid &= lp[flag].astype(bool)
        counts.records["vehicle_local_position (velocity valid)"] = int(valid.sum())
        if valid.any():
            vel = place_aiding(t, lp["timestamp"][valid].astype(float) * 1e-6, v[valid])
    for topic, field in (("airspeed_validated", "true_airspeed_m_s"), ("airspeed", "true_airspeed_m_s")):
        a = _topic(ulog, topic)
        if a is not None and field in a:
            airspeed = place_aiding(t, a["timestamp"].astype(float) * 1e-6, a[field].astype(float))
            counts.records[topic] = len(a[field])
            break
    mag = None
    for topic, cols in (("vehicle_magnetometer", [f"magnetometer_ga[{i}]" for i in range(3)]),
                        ("sensor_mag", ["x", "y", "z"])):
        mt = _topic(ulog, topic)
        if mt is not None and all(c in mt for c in cols):  # gauss, body FRD (calibrated in vehicle_magnetometer)
            mag = place_aiding(t, mt["timestamp"].astype(float) * 1e-6,
                               np.column_stack([mt[c] for c in cols]).astype(float))
            counts.records[topic] = len(mt["timestamp"])
            break
    position = None
    gp = _topic(ulog, "vehicle_global_position")
    if gp is not None and all(k in gp for k in ("lat", "lon", "alt")) and len(gp["lat"]):
        position = (float(gp["lat"][0]), float(gp["lon"][0]), float(gp["alt"][0]))
    info = ulog.msg_info_dict
    autopilot = "PX4" + (f" {info['ver_sw'][:8]}" if "ver_sw" in info else "") + (
        f" on {info['ver_hw']}" if "ver_hw" in info else "")
    table = ImuTable(t_s=t, gyro_rad_s=gyro, accel_m_s2=accel, mag_gauss=mag, airspeed_m_s=airspeed,
                     vel_ned_m_s=vel)
    return LogRead(path=str(path), format="ulog", imu=table, position_deg=position,
                   imu_source=f"sensor_combined instance {imu} (gyro_rad rad/s, accelerometer_m_s2 m/s^2)",
                   imu_instances=instances, reference=reference, alternatives={}, vibration=None,
                   autopilot=autopilot, counts=counts,
                   velocity_source=VELOCITY_FROM_AUTOPILOT if vel is not None else None)
