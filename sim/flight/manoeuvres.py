"""The suite's manoeuvre classes, built for any airframe of :mod:`gyrovert.sim.flight.airframes`.

Same vocabulary as :mod:`gyrovert.sim.flight.scenarios` (a :class:`~sim.scenarios.Plan` of phases, each a command
function of the state), parameterised by the airframe's speeds and limits instead of by name:

* planes: ``turn60`` (coordinated level turn at 60 deg bank, 2 g), ``loop`` (a loop at a held load
  factor), ``pullup`` (g-limited pull-up, push-over, level off), ``rollrev`` (fast roll reversals),
  ``accel`` (full power, then idle), ``turbulence`` (moderate Dryden turbulence), ``takeoff`` (roll,
  rotation, climb-out);
* the multicopter: ``hover`` (position hold in gusts), ``dash`` (fast straight dashes out and back, hard stops),
  ``circle`` (a fast circle at constant speed, then a stop).

Phase lengths scale with the requested duration.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from gyrovert.sim.flight.airframes import Airframe
from gyrovert.sim.flight.autopilot import Command
from gyrovert.sim.flight.multicopter import QuadCommand
from gyrovert.sim.flight.scenarios import Phase, PhaseContext, Plan

__all__ = ["LoopCommand", "build_plan", "BUILDERS"]


@dataclass(frozen=True)
class LoopCommand(Command):
    """Hold this body load factor with the elevator and zero roll rate with the aileron (a loop)."""

    load_factor: float = 4.0


def _hold(state, ctx: PhaseContext, **kw) -> Command:
    return Command(altitude_m=ctx.start.altitude_m, airspeed_m_s=ctx.start.airspeed_m_s, **kw)


def _hold_here(state, ctx: PhaseContext) -> Command:
    return Command(altitude_m=ctx.entry.altitude_m, airspeed_m_s=ctx.start.airspeed_m_s)


def _level(state, ctx: PhaseContext) -> Command:
    return Command(climb_rate_m_s=0.0, airspeed_m_s=ctx.start.airspeed_m_s)


def _turn60(a: Airframe, d: float) -> Plan:
    bank = math.radians(60.0)
    return Plan(a.altitude_m, a.airspeed_m_s, [
        Phase("level", 0.2 * d, _hold),
        Phase("turn 60 deg", 0.55 * d, lambda s, c: _hold(s, c, bank_rad=bank), manoeuvre=True),
        Phase("level", 0.25 * d, _hold),
    ])


def _loop(a: Airframe, d: float) -> Plan:
    """Full power, the load factor held until the pitch rate has turned the aircraft through 360 deg."""
    turned = {"rad": 0.0, "t": 0.0}

    def loop(s, c: PhaseContext):
        dt = c.t_in_phase_s - turned["t"]
        turned["t"] = c.t_in_phase_s
        if turned["rad"] < 2 * math.pi - 0.35:
            turned["rad"] += s.rates_rad_s[1] * max(dt, 0.0)
            return LoopCommand(load_factor=a.loop_n, throttle=1.0)
        return Command(climb_rate_m_s=0.0, airspeed_m_s=c.start.airspeed_m_s, n_min=0.3)

    pre = 0.2 * d
    return Plan(a.altitude_m, a.loop_airspeed_m_s or a.airspeed_m_s, [
        Phase("level", pre, _hold),
        Phase(f"loop {a.loop_n:g} g", 0.6 * d, loop, manoeuvre=True),
        Phase("level", 0.2 * d, _level),
    ])


def _pullup(a: Airframe, d: float) -> Plan:
    theta, n_max = math.radians(a.pullup_pitch_deg), a.pullup_n
    n_min = 0.0 if n_max > 4 else 0.3

    def pull(s, c):
        return Command(pitch_rad=theta, n_max=n_max, n_min=n_min, throttle=1.0)

    def push(s, c):
        return Command(climb_rate_m_s=0.0, airspeed_m_s=c.start.airspeed_m_s, n_min=n_min)

    return Plan(a.altitude_m, a.airspeed_m_s, [
        Phase("level", 0.25 * d, _hold),
        Phase(f"pull-up {n_max:g} g", 0.12 * d, pull, manoeuvre=True),
        Phase("push-over", 0.35 * d, push, manoeuvre=True),
        Phase("level", 0.28 * d, _level),
    ])


def _rollrev(a: Airframe, d: float) -> Plan:
    bank, half = math.radians(a.rollrev_bank_deg), a.rollrev_half_period_s

    def reverse(s, c):
        return _hold(s, c, bank_rad=bank if int(c.t_in_phase_s // half) % 2 == 0 else -bank)

    return Plan(a.altitude_m, a.airspeed_m_s, [
        Phase("level", 0.25 * d, _hold),
        Phase(f"roll reversals +-{a.rollrev_bank_deg:g} deg", 0.45 * d, reverse, manoeuvre=True),
        Phase("level", 0.3 * d, _hold),
    ])


def _accel(a: Airframe, d: float) -> Plan:
    def full(s, c):
        return Command(altitude_m=c.start.altitude_m, throttle=1.0)

    def idle(s, c):
        if s.airspeed_m_s > c.start.airspeed_m_s + 3.0:
            return Command(altitude_m=c.start.altitude_m, throttle=0.0)
        return _hold(s, c)

    return Plan(a.altitude_m, a.accel_slow_m_s or a.airspeed_m_s, [
        Phase("level", 0.2 * d, _hold),
        Phase("full power", 0.25 * d, full, manoeuvre=True),
        Phase("idle", 0.25 * d, idle, manoeuvre=True),
        Phase("level", 0.3 * d, _hold),
    ])


def _turbulence(a: Airframe, d: float) -> Plan:
    return Plan(a.altitude_m, a.airspeed_m_s, [
        Phase("calm", 0.15 * d, _hold),
        Phase("moderate turbulence", 0.7 * d, _hold, manoeuvre=True, turbulence=(3, 15.0)),
        Phase("calm", 0.15 * d, _hold),
    ])


def _takeoff(a: Airframe, d: float) -> Plan:
    theta = math.radians(a.climb_pitch_deg)

    def stand(s, c):
        return Command(on_ground=True, throttle=0.0, heading_rad=c.start.yaw_rad)

    def roll_and_climb(s, c):
        if s.height_agl_m < 1.0 and s.airspeed_m_s < a.v_rotate_m_s:
            return Command(on_ground=True, throttle=1.0, heading_rad=c.start.yaw_rad)
        return Command(pitch_rad=theta, n_max=1.3, throttle=1.0)

    return Plan(0.0, 0.0, [
        Phase("stand", 0.1 * d, stand, brakes=1.0),
        Phase("take-off roll and climb", 0.65 * d, roll_and_climb, manoeuvre=True),
        Phase("level", 0.25 * d, _hold_here),
    ], on_ground=True)


# ---- multicopter --------------------------------------------------------------------------------
def _quad_hold(a: Airframe):
    return lambda s, c: QuadCommand(altitude_m=a.altitude_m, yaw_rad=c.start.yaw_rad)


def _hover(a: Airframe, d: float) -> Plan:
    """Position hold: the F450's airframe has almost no drag, so JSBSim's gusts barely move it; the small
    velocity corrections a position controller makes in gusty air are flown instead (two incommensurate
    sines per axis, up to about 2 m/s), with the turbulence on."""

    def station_keeping(s, c):
        t = c.t_in_phase_s
        return QuadCommand(vel_north_m_s=1.2 * math.sin(0.7 * t) + 0.6 * math.sin(1.9 * t + 1.0),
                           vel_east_m_s=1.2 * math.sin(0.5 * t + 2.0) + 0.6 * math.sin(2.3 * t),
                           altitude_m=a.altitude_m, yaw_rad=c.start.yaw_rad)

    return Plan(a.altitude_m, 0.0, [
        Phase("hover", 0.2 * d, _quad_hold(a)),
        Phase("position hold in gusts", 0.8 * d, station_keeping, manoeuvre=True, turbulence=(3, 8.0)),
    ])


def _dash(a: Airframe, d: float, speed_m_s: float = 12.0) -> Plan:
    leg = 0.2 * d

    def go(v):
        return lambda s, c: QuadCommand(vel_north_m_s=v, altitude_m=a.altitude_m, yaw_rad=c.start.yaw_rad)

    return Plan(a.altitude_m, 0.0, [
        Phase("hover", 0.2 * d, _quad_hold(a)),
        Phase(f"dash north {speed_m_s:g} m/s", leg, go(speed_m_s), manoeuvre=True),
        Phase(f"dash south {speed_m_s:g} m/s", leg, go(-speed_m_s), manoeuvre=True),
        Phase("stop", 0.4 * d, _quad_hold(a)),
    ])


def _circle(a: Airframe, d: float, speed_m_s: float = 10.0, radius_m: float = 20.0) -> Plan:
    w = speed_m_s / radius_m

    def circle(s, c):
        ph = w * c.t_in_phase_s
        ramp = min(1.0, c.t_in_phase_s / 2.0)  # 2 s to get up to speed
        v = speed_m_s * ramp
        return QuadCommand(vel_north_m_s=-v * math.sin(ph), vel_east_m_s=v * math.cos(ph),
                           accel_north_m_s2=-v * w * math.cos(ph), accel_east_m_s2=-v * w * math.sin(ph),
                           altitude_m=a.altitude_m, yaw_rad=c.start.yaw_rad)

    return Plan(a.altitude_m, 0.0, [
        Phase("hover", 0.2 * d, _quad_hold(a)),
        Phase(f"circle {speed_m_s:g} m/s r {radius_m:g} m", 0.55 * d, circle, manoeuvre=True),
        Phase("stop", 0.25 * d, _quad_hold(a)),
    ])


BUILDERS: dict[str, Callable[[Airframe, float], Plan]] = {
    "turn60": _turn60, "loop": _loop, "pullup": _pullup, "rollrev": _rollrev, "accel": _accel,
    "turbulence": _turbulence, "takeoff": _takeoff, "hover": _hover, "dash": _dash, "circle": _circle,
}


def build_plan(airframe: Airframe, manoeuvre: str, duration_s: float) -> Plan:
    if manoeuvre not in airframe.manoeuvres:
        raise ValueError(f"{airframe.name} does not fly {manoeuvre!r}; it flies {', '.join(airframe.manoeuvres)}")
    return BUILDERS[manoeuvre](airframe, duration_s)
