"""A quadcopter pilot for JSBSim's F450: velocity, attitude and rate loops and the motor mixer.

The F450's own flight-control file is not usable as shipped (its yaw loop reads a sensor system the
wheel does not ship, and its loops are off), so this drives the four ESC inputs ``fcs/cmdFR_ext_nd``,
``cmdAL``, ``cmdFL``, ``cmdAR`` (0..1) directly, the way a multicopter autopilot does:

* velocity (NED) error -> horizontal acceleration command, limited by the tilt limit; altitude error
  -> climb rate -> vertical acceleration (PI: the integrator finds the hover throttle);
* the acceleration -> roll and pitch commands (the thrust vector, at the commanded heading) and the
  collective (thrust ~ throttle^2 for a fixed-pitch propeller);
* attitude error -> body-rate command -> PI on the rate error -> the mixer. Mixer signs are those of
  the F450's FlightControl.xml (roll right: left motors up; pitch up: front motors up; yaw right:
  the motors of ``sense`` +1 up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2
from gyrovert.sim.flight.jsbsim_adapter import FlightState, JsbsimAircraft

__all__ = ["QuadCommand", "QuadPilot", "MOTORS"]

G0 = STANDARD_GRAVITY_M_S2
MOTORS = ("FR", "AL", "FL", "AR")
# (roll, pitch, yaw) signs per motor, from the model's own mixer
_MIX = {"FR": (-1.0, 1.0, 1.0), "AL": (1.0, -1.0, 1.0), "FL": (1.0, 1.0, -1.0), "AR": (-1.0, -1.0, -1.0)}


@dataclass(frozen=True)
class QuadCommand:
    """Fly at this NED velocity (horizontal), hold this altitude, point at this heading."""

    vel_north_m_s: float = 0.0
    vel_east_m_s: float = 0.0
    altitude_m: float = 100.0
    yaw_rad: float = 0.0
    accel_north_m_s2: float = 0.0
    """Feed-forward of the horizontal acceleration (a circle's centripetal term)."""
    accel_east_m_s2: float = 0.0


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@dataclass(frozen=True)
class QuadGains:
    k_vel: float = 1.2  # horizontal acceleration per velocity error, 1/s
    max_tilt_rad: float = math.radians(40)
    k_alt: float = 1.0  # climb rate per altitude error, 1/s
    vs_max_m_s: float = 3.0
    k_vs: float = 2.0  # vertical acceleration per climb-rate error, 1/s
    ki_vs: float = 0.05  # collective integrator per climb-rate error
    hover_throttle: float = 0.42
    k_att: float = 6.0  # body rate per attitude error, 1/s
    k_yaw: float = 2.0
    rate_max_rad_s: float = math.radians(200)
    kp_rate: float = 0.05  # differential throttle per rate error, 1/(rad/s)
    ki_rate: float = 0.05
    kp_yaw_rate: float = 0.3
    ki_yaw_rate: float = 0.1


class QuadPilot:
    """``act(aircraft, state, command)`` sets the four motor inputs."""

    def __init__(self, dt_s: float, gains: QuadGains | None = None) -> None:
        self.g = gains or QuadGains()
        self.dt_s = dt_s
        self._i_collective = 0.0
        self._i_rate = [0.0, 0.0, 0.0]

    def act(self, ac: JsbsimAircraft, s: FlightState, c: QuadCommand) -> None:
        for name, u in zip(MOTORS, self.motors(s, c), strict=True):
            ac.set_property(f"fcs/cmd{name}_ext_nd", u)

    def motors(self, s: FlightState, c: QuadCommand) -> tuple[float, ...]:
        g, dt = self.g, self.dt_s
        vn, ve, vd = s.vel_ned_m_s
        a_max = G0 * math.tan(g.max_tilt_rad)
        an = c.accel_north_m_s2 + g.k_vel * (c.vel_north_m_s - vn)
        ae = c.accel_east_m_s2 + g.k_vel * (c.vel_east_m_s - ve)
        a_h = math.hypot(an, ae)
        if a_h > a_max:
            an, ae = an * a_max / a_h, ae * a_max / a_h
        vs_cmd = _clip(g.k_alt * (c.altitude_m - s.altitude_m), -g.vs_max_m_s, g.vs_max_m_s)
        e_vs = vs_cmd + vd
        a_up = g.k_vs * e_vs
        self._i_collective = _clip(self._i_collective + g.ki_vs * e_vs * dt, -0.3, 0.3)

        # thrust vector at the commanded heading
        cy, sy = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        ax, ay = cy * an + sy * ae, -sy * an + cy * ae
        lift = max(G0 + a_up, 0.3 * G0)
        pitch_cmd = math.atan2(-ax, lift)
        roll_cmd = math.atan2(ay * math.cos(pitch_cmd), lift)
        cos_tilt = max(math.cos(s.roll_rad) * math.cos(s.pitch_rad), 0.5)
        collective = g.hover_throttle * math.sqrt(math.hypot(lift, math.hypot(ax, ay)) / G0 / cos_tilt) \
            + self._i_collective

        # attitude -> rates -> differential throttle
        rmax = g.rate_max_rad_s
        p_cmd = _clip(g.k_att * (roll_cmd - s.roll_rad), -rmax, rmax)
        q_cmd = _clip(g.k_att * (pitch_cmd - s.pitch_rad), -rmax, rmax)
        r_cmd = _clip(g.k_yaw * math.remainder(c.yaw_rad - s.yaw_rad, 2 * math.pi), -1.0, 1.0)
        out = []
        for i, (cmd, rate, kp, ki) in enumerate(((p_cmd, s.rates_rad_s[0], g.kp_rate, g.ki_rate),
                                                 (q_cmd, s.rates_rad_s[1], g.kp_rate, g.ki_rate),
                                                 (r_cmd, s.rates_rad_s[2], g.kp_yaw_rate, g.ki_yaw_rate))):
            e = cmd - rate
            self._i_rate[i] = _clip(self._i_rate[i] + ki * e * dt, -0.1, 0.1)
            out.append(kp * e + self._i_rate[i])
        d_roll, d_pitch, d_yaw = out
        d_yaw = _clip(d_yaw, -0.15, 0.15)
        return tuple(_clip(collective + mr * d_roll + mp * d_pitch + my * d_yaw, 0.0, 1.0)
                     for mr, mp, my in (_MIX[m] for m in MOTORS))
