"""The airframes of ``gyrovert sim suite``: JSBSim models from the jsbsim wheel, how to fly each, which half it is in.

Every entry was checked in jsbsim 1.3.3: it loads, JSBSim trims it (or, where it does not, the pilot
flies it level from the initial condition for ``settle_s`` before the record starts) and the pilot flies
the manoeuvres listed for it. Measured, and why some are not flown:

* ``pa28``, ``pc7``, ``p51d``: ``do_trim`` fails in level flight ("udot doesn't appear to be trimmable"),
  also after the engines are started; they start untrimmed, their engines started with magnetos and
  starter (``propulsion/set-running`` alone leaves the p51d's at 0 rpm), and the pilot levels
  them off in 15 s. The pa28 cannot hold its speed: it loses 10-20 m/s over a run even at full throttle
  (it pulls only 1.8 g and loses 180 m in the 60-degree turn), so its runs carry a slow deceleration; the
  p51d settles near 158 m/s and needs a tenth of the c172x's rudder loop (a quarter oscillates at
  15 m/s^2 of lateral specific force once its engine runs). Loops are not flown on these three (the
  p51d's and the pc7's stall at the top, under 8 m/s).
* ``f15``, ``f22``: neither the c172x loops scaled to their speed nor the f16's keep them in the air (they
  depart within seconds, rolling through 180 deg); ``c310`` does not trim either (not tried further).
* Not flown where they fail: loops on the A4 and T38 (they leave the loop diving, inverted, before the
  pilot recovers), the take-off of the c182 (full throttle on the runway, it does not move).
* ``F450`` (the quadcopter) loads, but its own flight-control file reads ``sensor/imu/gyroZ_rps`` from a
  sensor system that is not shipped; it is flown here through its per-motor inputs
  (``fcs/cmd??_ext_nd``) by :mod:`gyrovert.sim.flight.multicopter` instead.

The TUNE / CHECK split is by airframe (fixed, documented in the README): tune on the TUNE half, report the
CHECK half; a change that helps one and hurts the other is rejected. The F450 is the only multicopter, so
it is in both halves with twice the seeds: even seed indices TUNE, odd CHECK.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from gyrovert.sim.flight.autopilot import GAINS, Gains
from gyrovert.sim.flight.jsbsim_adapter import KT_TO_M_S

__all__ = ["Airframe", "AIRFRAMES", "PLANE_MANOEUVRES", "MULTICOPTER_MANOEUVRES", "get_airframe"]

PLANE_MANOEUVRES = ("turn60", "loop", "pullup", "rollrev", "accel", "turbulence", "takeoff")
MULTICOPTER_MANOEUVRES = ("hover", "dash", "circle")
NO_LOOP_NO_TAKEOFF = ("turn60", "pullup", "rollrev", "accel", "turbulence")


@dataclass(frozen=True)
class Airframe:
    """One JSBSim model and how the suite's pilot flies it (SI units; speeds are calibrated)."""

    name: str
    """JSBSim model directory in the wheel (``aircraft/NAME``)."""
    kind: str
    """``plane`` (the loops of :mod:`gyrovert.sim.flight.autopilot`) or ``multicopter``
    (:mod:`gyrovert.sim.flight.multicopter`)."""
    split: str
    """``tune`` or ``check`` (the multicopter: ``both``, split by seed)."""
    description: str
    altitude_m: float = 1000.0
    airspeed_m_s: float = 0.0
    gains: Gains | None = None
    manoeuvres: tuple[str, ...] = PLANE_MANOEUVRES
    loop_n: float = 3.5
    """Load factor held through the loop, g."""
    loop_airspeed_m_s: float = 0.0
    """Entry speed of the loop (a dive to it is not flown: the loop starts from level flight at this speed)."""
    pullup_n: float = 2.5
    pullup_pitch_deg: float = 20.0
    rollrev_bank_deg: float = 45.0
    rollrev_half_period_s: float = 3.0
    accel_slow_m_s: float = 0.0
    """Starting (slow) speed of the full-power acceleration."""
    v_rotate_m_s: float = 28.0
    climb_pitch_deg: float = 8.0
    trim: bool = True
    """False: JSBSim cannot trim it; it starts from the initial condition at ``throttle0`` and the pilot
    flies it level during ``settle_s`` before the record starts."""
    throttle0: float = 0.7
    settle_s: float = 1.0
    """Flown before the record starts (the trim's transient; the quadcopter's motors spinning up)."""


def _prop_gains(v_m_s: float, ref: Gains = GAINS["c172x"], v_ref_m_s: float = 100 * KT_TO_M_S,
                power: float = 1.0, yaw: float = 1.0) -> Gains:
    """The c172x loops scaled to another speed. Surface effectiveness grows with dynamic pressure (~V^2),
    but the rate loops also need more bandwidth at speed: ``(V_ref / V) ** power``, power 1 (measured:
    with 2 the A4 and T38 fly 5-g pull-ups at under 2 g and lose 600 m in a 60-degree turn).

    ``yaw`` scales the ball-centring rudder loop. Measured (RMS lateral specific force over 40 s): with the
    c172x's gains the c172p, c182, pa28, p51d, A4 and T38 oscillate in yaw at about 0.3 Hz (2.6-4.9 m/s^2
    in turbulence or in the 60-degree turn), the t6texan2 at up to 8.6 m/s^2; a quarter of the gain brings
    them to 0.1-0.8 m/s^2, the t6texan2 needs none (0.65-0.75), the p51d a tenth (0.15 in the turn, 1.8 in
    turbulence)."""
    k = (v_ref_m_s / v_m_s) ** power
    return replace(ref, kp_roll=ref.kp_roll * k, ki_roll=ref.ki_roll * k, kp_pitch=ref.kp_pitch * k,
                   ki_pitch=ref.ki_pitch * k, k_ff_n=ref.k_ff_n * k, kp_yaw=ref.kp_yaw * yaw,
                   ki_yaw=ref.ki_yaw * yaw)


_C172X_V = 100 * KT_TO_M_S
_F16_V = 450 * KT_TO_M_S

AIRFRAMES: dict[str, Airframe] = {a.name: a for a in (
    # ---- TUNE half ----
    Airframe("c172x", "plane", "tune", "Cessna 172 (the original bench's)", 1000.0, _C172X_V, GAINS["c172x"],
             loop_n=3.5, loop_airspeed_m_s=120 * KT_TO_M_S, accel_slow_m_s=80 * KT_TO_M_S),
    Airframe("f16", "plane", "tune", "F-16, fly-by-wire (the original bench's)", 3000.0, _F16_V, GAINS["f16"],
             loop_n=5.0, loop_airspeed_m_s=_F16_V, pullup_n=5.5, pullup_pitch_deg=30.0, rollrev_bank_deg=80.0,
             rollrev_half_period_s=2.0, accel_slow_m_s=300 * KT_TO_M_S, v_rotate_m_s=80.0, climb_pitch_deg=10.0,
             manoeuvres=PLANE_MANOEUVRES[:-1]),
    Airframe("c172p", "plane", "tune", "Cessna 172P", 1000.0, _C172X_V, _prop_gains(_C172X_V, yaw=0.25),
             loop_airspeed_m_s=120 * KT_TO_M_S, accel_slow_m_s=80 * KT_TO_M_S),
    Airframe("A4", "plane", "tune", "Douglas A-4 Skyhawk", 3000.0, 400 * KT_TO_M_S,
             _prop_gains(400 * KT_TO_M_S, yaw=0.25),
             pullup_n=5.0, pullup_pitch_deg=30.0, rollrev_bank_deg=60.0, rollrev_half_period_s=3.5,
             accel_slow_m_s=300 * KT_TO_M_S, manoeuvres=NO_LOOP_NO_TAKEOFF),
    Airframe("p51d", "plane", "tune", "North American P-51D Mustang (untrimmed: JSBSim cannot trim it)", 2000.0,
             250 * KT_TO_M_S, _prop_gains(250 * KT_TO_M_S, yaw=0.1), accel_slow_m_s=200 * KT_TO_M_S, trim=False,
             throttle0=0.9, settle_s=15.0, manoeuvres=NO_LOOP_NO_TAKEOFF),
    # ---- CHECK half ----
    Airframe("J3Cub", "plane", "check", "Piper J-3 Cub", 500.0, 65 * KT_TO_M_S, _prop_gains(65 * KT_TO_M_S),
             loop_n=3.0, loop_airspeed_m_s=80 * KT_TO_M_S, pullup_n=2.2, accel_slow_m_s=50 * KT_TO_M_S,
             v_rotate_m_s=20.0),
    Airframe("c182", "plane", "check", "Cessna 182", 1000.0, 110 * KT_TO_M_S, _prop_gains(110 * KT_TO_M_S, yaw=0.25),
             loop_n=3.5, loop_airspeed_m_s=130 * KT_TO_M_S, accel_slow_m_s=85 * KT_TO_M_S,
             manoeuvres=PLANE_MANOEUVRES[:-1]),
    Airframe("t6texan2", "plane", "check", "Beechcraft T-6 Texan II, turboprop trainer", 2000.0, 200 * KT_TO_M_S,
             _prop_gains(200 * KT_TO_M_S, yaw=0.0), loop_n=4.0, loop_airspeed_m_s=200 * KT_TO_M_S, pullup_n=4.0,
             rollrev_bank_deg=60.0, accel_slow_m_s=150 * KT_TO_M_S, manoeuvres=PLANE_MANOEUVRES[:-1]),
    Airframe("T38", "plane", "check", "Northrop T-38 Talon", 3000.0, 400 * KT_TO_M_S,
             _prop_gains(400 * KT_TO_M_S, yaw=0.25),
             pullup_n=5.0, pullup_pitch_deg=30.0, rollrev_bank_deg=60.0, rollrev_half_period_s=3.5,
             accel_slow_m_s=300 * KT_TO_M_S, manoeuvres=NO_LOOP_NO_TAKEOFF),
    Airframe("pc7", "plane", "check", "Pilatus PC-7, turboprop trainer (untrimmed: JSBSim cannot trim it)",
             2000.0, 180 * KT_TO_M_S, _prop_gains(180 * KT_TO_M_S), accel_slow_m_s=140 * KT_TO_M_S, trim=False,
             settle_s=15.0, manoeuvres=NO_LOOP_NO_TAKEOFF),
    Airframe("pa28", "plane", "check", "Piper PA-28 (untrimmed: JSBSim cannot trim it)", 1000.0, 100 * KT_TO_M_S,
             _prop_gains(100 * KT_TO_M_S, yaw=0.25), accel_slow_m_s=75 * KT_TO_M_S, trim=False, throttle0=0.9,
             settle_s=15.0, manoeuvres=NO_LOOP_NO_TAKEOFF),
    # ---- both, by seed ----
    Airframe("F450", "multicopter", "both", "DJI F450 quadcopter, 1.4 kg (motors driven by sim/flight/multicopter.py)",
             100.0, 0.0, None, manoeuvres=MULTICOPTER_MANOEUVRES, trim=False, settle_s=3.0),
)}


def get_airframe(name: str) -> Airframe:
    if name not in AIRFRAMES:
        raise ValueError(f"unknown airframe {name!r}; expected one of {', '.join(AIRFRAMES)}")
    return AIRFRAMES[name]

