"""The pilot: simple PD/PI loops on ``fcs/*-cmd-norm`` that fly the manoeuvres.

JSBSim's built-in autopilots cap the bank near 30 degrees; these loops fly steady 60-degree
coordinated turns, g-limited pull-ups and fast roll reversals in ``c172x`` and ``f16``.

Structure (cascaded, every loop a PD or PI):

* roll: bank error -> roll-rate command (limited) -> aileron (PI on the rate error);
* pitch: altitude error -> climb-rate command -> flight-path + alpha -> pitch command, or a pitch
  command directly; pitch error -> pitch-rate command, limited so that the load factor stays below
  ``n_max`` (``q <= (n_max - cos(theta)) g / V``), plus the turn's own pitch rate
  ``g sin(phi) tan(phi) / V`` -> elevator (PI on the rate error; +elevator is nose down);
* yaw: lateral specific force (the ball) -> rudder (PI, for coordination; +rudder yaws left);
* throttle: fixed, or PI on true airspeed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2
from gyrovert.sim.flight.jsbsim_adapter import FlightState

__all__ = ["Gains", "GAINS", "Command", "Autopilot"]

G0 = STANDARD_GRAVITY_M_S2


@dataclass(frozen=True)
class Gains:
    """Loop gains of one aircraft (tuned on the JSBSim model, jsbsim 1.3.3)."""

    k_bank: float  # roll-rate command per bank error, 1/s
    p_max_rad_s: float  # roll-rate command limit
    p_dot_max_rad_s2: float  # slew limit of the roll-rate command (a step in it jolts the f16 FCS)
    kp_roll: float  # aileron per roll-rate error, 1/(rad/s)
    ki_roll: float
    k_pitch: float  # pitch-rate command per pitch error, 1/s
    kp_pitch: float  # elevator per pitch-rate error
    ki_pitch: float
    k_alt: float  # climb-rate command per altitude error, 1/s
    vs_max_m_s: float
    ki_vs: float  # pitch command per integrated climb-rate error, rad/m
    kp_yaw: float  # rudder per lateral specific force, 1/g
    ki_yaw: float
    rudder_limit: float  # |rudder command| limit (the f16 yaw damper needs more than 1)
    kp_speed: float  # throttle per airspeed error, 1/(m/s)
    ki_speed: float
    n_max: float  # load-factor limit of the pitch loop
    k_ff_n: float = 0.0  # elevator per g of commanded load-factor increment (feed-forward)
    kp_heading: float = 2.0  # rudder per heading error on the ground, 1/rad (+rudder yaws left)
    kd_heading: float = 1.0


K_FF_C172 = 0.1
K_FF_F16 = 0.12
# A quirk of the JSBSim f16 model (jsbsim 1.3.3) the bench lives with: the aileron makes a normal
# force. +0.2 aileron (roll right) drops the load factor to 0.72 g within 0.5 s at 450 kt, -0.2 raises
# it to 1.28 g (other controls fixed); the truth stays kinematically consistent (f = C (dv/dt - g)),
# so the f16's fast rolls come with brief -0.4..+2 g excursions. Elevator feed-forward cannot cancel
# a direct force (tried: no effect), so it is left in.
GAINS: dict[str, Gains] = {
    "c172x": Gains(k_bank=1.5, p_max_rad_s=math.radians(45), p_dot_max_rad_s2=math.radians(90),
                   kp_roll=1.2, ki_roll=1.0,
                   k_pitch=2.0, kp_pitch=3.0, ki_pitch=1.0, k_alt=0.15, vs_max_m_s=5.0, ki_vs=0.002,
                   kp_yaw=-4.0, ki_yaw=-4.0, rudder_limit=1.0, kp_speed=0.05, ki_speed=0.01, n_max=3.5,
                   k_ff_n=K_FF_C172),
    # The f16's own FCS is a g / roll-rate command system: the loops above it need little integral action.
    "f16": Gains(k_bank=3.0, p_max_rad_s=math.radians(150), p_dot_max_rad_s2=math.radians(300),
                 kp_roll=0.5, ki_roll=0.5,
                 k_pitch=2.0, kp_pitch=3.0, ki_pitch=0.5, k_alt=0.08, vs_max_m_s=30.0, ki_vs=0.001,
                 kp_yaw=-1.0, ki_yaw=-4.0, rudder_limit=5.0, kp_speed=0.05, ki_speed=0.02, n_max=7.0,
                 k_ff_n=K_FF_F16),
}


@dataclass(frozen=True)
class Command:
    """What the pilot is asked to do at one instant."""

    bank_rad: float = 0.0
    altitude_m: float | None = None
    """Hold this altitude (None: hold ``climb_rate_m_s``, or fly ``pitch_rad`` when that is None too)."""
    climb_rate_m_s: float | None = None
    pitch_rad: float = 0.0
    throttle: float | None = None
    """Fixed throttle (None: hold ``airspeed_m_s``)."""
    airspeed_m_s: float | None = None
    n_max: float | None = None
    """Load-factor limit for this phase (None: the aircraft's)."""
    n_min: float = 0.0
    """Lowest load factor the pitch loop may command (a push-over stops at this)."""
    on_ground: bool = False
    """Take-off roll: wings level with the aileron, heading held with rudder and nose-wheel
    steering, the elevator at ``elevator`` (the pitch loops are off until rotation)."""
    elevator: float = 0.0
    heading_rad: float = 0.0


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


class Autopilot:
    """Cascaded PD/PI loops; ``controls(state, command)`` -> (aileron, elevator, rudder, throttle)."""

    def __init__(self, aircraft: str, dt_s: float, throttle0: float, gains: Gains | None = None) -> None:
        if gains is None and aircraft not in GAINS:
            raise ValueError(f"no autopilot gains for aircraft {aircraft!r}; expected one of {', '.join(GAINS)}")
        self.g = gains if gains is not None else GAINS[aircraft]
        self.dt_s = dt_s
        self._i_roll = 0.0
        self._p_cmd = 0.0
        self._i_pitch = 0.0
        self._i_vs = 0.0
        self._i_yaw = 0.0
        self._i_speed = throttle0

    def controls(self, s: FlightState, c: Command) -> tuple[float, float, float, float]:
        g, dt = self.g, self.dt_s
        p, q, r = s.rates_rad_s
        v = max(s.airspeed_m_s, 10.0)

        # roll
        bank_err = math.remainder(c.bank_rad - s.roll_rad, 2 * math.pi)
        p_cmd = _clip(g.k_bank * bank_err, -g.p_max_rad_s, g.p_max_rad_s)
        dp = g.p_dot_max_rad_s2 * dt
        p_cmd = self._p_cmd = _clip(p_cmd, self._p_cmd - dp, self._p_cmd + dp)
        e_p = p_cmd - p
        self._i_roll = _clip(self._i_roll + g.ki_roll * e_p * dt, -0.5, 0.5)
        aileron = _clip(g.kp_roll * e_p + self._i_roll, -1.0, 1.0)

        if c.on_ground:
            e_psi = math.remainder(c.heading_rad - s.yaw_rad, 2 * math.pi)
            rudder = _clip(-(g.kp_heading * e_psi - g.kd_heading * r), -1.0, 1.0)
            throttle = c.throttle if c.throttle is not None else 1.0
            return aileron, c.elevator, rudder, throttle

        # pitch
        if c.altitude_m is not None or c.climb_rate_m_s is not None:
            vs = -s.vel_ned_m_s[2]
            if c.altitude_m is not None:
                vs_cmd = _clip(g.k_alt * (c.altitude_m - s.altitude_m), -g.vs_max_m_s, g.vs_max_m_s)
            else:
                vs_cmd = c.climb_rate_m_s
            if abs(vs_cmd - vs) < 5.0:  # conditional integration: no wind-up during a climb or a push-over
                self._i_vs = _clip(self._i_vs + g.ki_vs * (vs_cmd - vs) * dt, -0.1, 0.1)
            gamma_cmd = math.asin(_clip(vs_cmd / v, -0.5, 0.5))
            theta_cmd = gamma_cmd + s.alpha_rad * math.cos(s.roll_rad) + self._i_vs
        else:
            theta_cmd = c.pitch_rad
        n_max = c.n_max if c.n_max is not None else g.n_max
        phi = _clip(s.roll_rad, -1.4, 1.4)
        q_turn = G0 * math.sin(phi) * math.tan(phi) / v
        q_hi = max((n_max - math.cos(s.pitch_rad)) * G0 / v, 0.02)
        q_lo = min((c.n_min - math.cos(s.pitch_rad)) * G0 / v, -0.02)
        q_cmd = _clip(g.k_pitch * (theta_cmd - s.pitch_rad) * math.cos(phi) + q_turn, q_lo, q_hi)
        e_q = q_cmd - q
        self._i_pitch = _clip(self._i_pitch + g.ki_pitch * e_q * dt, -1.0, 1.0)
        # feed-forward of the load factor the commanded pitch rate needs, dn = V q / g
        elevator = -_clip(g.kp_pitch * e_q + self._i_pitch + g.k_ff_n * v * q_cmd / G0, -1.0, 1.0)

        # yaw: centre the ball (zero lateral specific force, what "coordinated" means to a pilot and to
        # the accelerometer); -f_y / g has the sign of the sideslip it comes from
        e_y = -s.specific_force_m_s2[1] / G0
        self._i_yaw = _clip(self._i_yaw + g.ki_yaw * e_y * dt, -g.rudder_limit, g.rudder_limit)
        rudder = _clip(g.kp_yaw * e_y + self._i_yaw, -g.rudder_limit, g.rudder_limit)

        # throttle
        if c.throttle is not None:
            throttle = c.throttle
            self._i_speed = throttle
        else:
            e_v = (c.airspeed_m_s or v) - s.airspeed_m_s
            self._i_speed = _clip(self._i_speed + g.ki_speed * e_v * dt, 0.0, 1.0)
            throttle = _clip(g.kp_speed * e_v + self._i_speed, 0.0, 1.0)
        return aileron, elevator, rudder, throttle
