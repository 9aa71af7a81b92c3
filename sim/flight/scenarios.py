"""The manoeuvres: named scenarios, each steady flight, the manoeuvre, steady flight again.

A scenario is a list of phases; each phase says for how long, what the pilot is asked to do (a
function of the state and of the state when the phase began) and whether it belongs to the
manoeuvre window (scored separately, and recovery is timed from its end). Phase lengths scale with
the requested duration so that a short test version flies the same geometry.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from gyrovert.sim.flight.autopilot import Command
from gyrovert.sim.flight.jsbsim_adapter import KT_TO_M_S, FlightState

__all__ = ["Phase", "Plan", "Scenario", "SCENARIOS", "get_scenario"]


@dataclass(frozen=True)
class PhaseContext:
    entry: FlightState
    """The state when the phase began."""
    start: FlightState
    """The state at the start of the flight (after trim)."""
    t_in_phase_s: float


CommandFn = Callable[[FlightState, PhaseContext], Command]


@dataclass(frozen=True)
class Phase:
    name: str
    duration_s: float
    command: CommandFn
    manoeuvre: bool = False
    turbulence: tuple[int, float] | None = None
    """(severity, wind at 20 ft in m/s) switched on for this phase; None: calm."""
    brakes: float = 0.0


@dataclass(frozen=True)
class Plan:
    altitude_m: float
    airspeed_m_s: float
    phases: list[Phase]
    on_ground: bool = False

    @property
    def duration_s(self) -> float:
        return sum(p.duration_s for p in self.phases)


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    aircraft: tuple[str, ...]
    """Aircraft it is flown with; the first is the default."""
    default_duration_s: float
    build: Callable[[str, float], Plan] = field(repr=False)
    min_duration_s: float = 20.0


# cruise conditions per aircraft: altitude (m), calibrated airspeed (m/s)
CRUISE = {"c172x": (1000.0, 100 * KT_TO_M_S), "f16": (3000.0, 450 * KT_TO_M_S)}


def _hold(state: FlightState, ctx: PhaseContext, **kw) -> Command:
    """Level flight at the starting altitude and true airspeed."""
    return Command(altitude_m=ctx.start.altitude_m, airspeed_m_s=ctx.start.airspeed_m_s, **kw)


def _hold_here(state: FlightState, ctx: PhaseContext) -> Command:
    """Level off and hold the altitude and airspeed the phase began with."""
    return Command(altitude_m=ctx.entry.altitude_m, airspeed_m_s=ctx.entry.airspeed_m_s)


def _level(state: FlightState, ctx: PhaseContext) -> Command:
    """Level flight at zero climb rate (no altitude to capture, so no overshoot) and the starting airspeed."""
    return Command(climb_rate_m_s=0.0, airspeed_m_s=ctx.start.airspeed_m_s)


def _split(duration: float, pre: float, post: float) -> tuple[float, float, float]:
    return pre * duration, (1.0 - pre - post) * duration, post * duration


def _turn(bank_deg: float) -> Callable[[str, float], Plan]:
    def build(aircraft: str, duration: float) -> Plan:
        alt, v = CRUISE[aircraft]
        pre, man, post = _split(duration, 0.2, 0.25)
        bank = math.radians(bank_deg)
        return Plan(alt, v, [
            Phase("level", pre, _hold),
            Phase(f"turn {bank_deg:g} deg", man, lambda s, c: _hold(s, c, bank_rad=bank), manoeuvre=True),
            Phase("level", post, _hold),
        ])
    return build


def _pullup(aircraft: str, duration: float) -> Plan:
    alt, v = CRUISE[aircraft]
    if aircraft == "f16":  # at 350 kt 5 g is a 12 deg/s pitch rate, and a 0-g push-over takes 7 s
        v, n_max, theta, n_min = 350 * KT_TO_M_S, 5.5, math.radians(30), 0.0
    else:
        n_max, theta, n_min = 2.5, math.radians(20), 0.3
    pre = 0.3 * duration
    pull, push = (4.0, 14.0) if aircraft == "f16" else (4.0, 10.0)
    post = max(duration - pre - pull - push, 5.0)

    def pull_cmd(s, c):
        return Command(pitch_rad=theta, n_max=n_max, n_min=n_min, throttle=1.0)

    def push_cmd(s, c):  # back to level flight at n_min or more, then hold whatever altitude that leaves
        return Command(climb_rate_m_s=0.0, airspeed_m_s=c.start.airspeed_m_s, n_min=n_min)

    return Plan(alt, v, [
        Phase("level", pre, _hold),
        Phase(f"pull-up {n_max:g} g", pull, pull_cmd, manoeuvre=True),
        Phase("push-over", push, push_cmd, manoeuvre=True),
        Phase("level", post, _level),
    ])


def _accel(aircraft: str, duration: float) -> Plan:
    alt, v = CRUISE[aircraft]
    v0 = (300 if aircraft == "f16" else 80) * KT_TO_M_S
    pre, man, post = _split(duration, 0.2, 0.3)

    def full(s, c):
        return Command(altitude_m=c.start.altitude_m, throttle=1.0)

    def idle(s, c):  # idle until nearly back at the starting speed, then hold it
        if s.airspeed_m_s > c.start.airspeed_m_s + 3.0:
            return Command(altitude_m=c.start.altitude_m, throttle=0.0)
        return _hold(s, c)

    return Plan(alt, v0, [
        Phase("level", pre, _hold),
        Phase("full power", man / 2, full, manoeuvre=True),
        Phase("idle", man / 2, idle, manoeuvre=True),
        Phase("level", post, _hold),
    ])


def _takeoff(aircraft: str, duration: float) -> Plan:
    v_rotate, theta_climb = (28.0, math.radians(8)) if aircraft == "c172x" else (80.0, math.radians(10))
    pre = 0.1 * duration
    roll_climb = 0.65 * duration
    post = duration - pre - roll_climb

    def stand(s, c):
        return Command(on_ground=True, throttle=0.0, heading_rad=c.start.yaw_rad)

    def roll_and_climb(s, c):
        if s.height_agl_m < 1.0 and s.airspeed_m_s < v_rotate:
            return Command(on_ground=True, throttle=1.0, heading_rad=c.start.yaw_rad)
        return Command(pitch_rad=theta_climb, n_max=1.3, throttle=1.0)

    return Plan(0.0, 0.0, [
        Phase("stand", pre, stand, brakes=1.0),
        Phase("take-off roll and climb", roll_climb, roll_and_climb, manoeuvre=True),
        Phase("level", post, _hold_here),
    ], on_ground=True)


def _rollrev(aircraft: str, duration: float) -> Plan:
    alt, v = CRUISE[aircraft]
    bank, half_period = (math.radians(80), 2.0) if aircraft == "f16" else (math.radians(45), 3.0)
    pre, man, post = _split(duration, 0.25, 0.3)

    def reverse(s, c):
        k = int(c.t_in_phase_s // half_period)
        return _hold(s, c, bank_rad=bank if k % 2 == 0 else -bank)

    return Plan(alt, v, [
        Phase("level", pre, _hold),
        Phase(f"roll reversals +-{math.degrees(bank):.0f} deg", man, reverse, manoeuvre=True),
        Phase("level", post, _hold),
    ])


def _turbulence(aircraft: str, duration: float) -> Plan:
    alt, v = CRUISE[aircraft]
    pre, man, post = _split(duration, 0.15, 0.15)
    return Plan(alt, v, [
        Phase("calm", pre, _hold),
        Phase("moderate turbulence", man, _hold, manoeuvre=True, turbulence=(3, 15.0)),
        Phase("calm", post, _hold),
    ])


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("turn15", "coordinated level turn at 15 deg bank (|f| changes by 3.5 %: the hard case)",
             ("c172x", "f16"), 150.0, _turn(15)),
    Scenario("turn30", "coordinated level turn at 30 deg bank", ("c172x", "f16"), 150.0, _turn(30)),
    Scenario("turn60", "coordinated level turn at 60 deg bank (2 g)", ("c172x", "f16"), 150.0, _turn(60)),
    Scenario("pullup", "g-limited pull-up to a climb (f16 5 g, c172x 2.5 g), push-over, level off",
             ("f16", "c172x"), 60.0, _pullup, min_duration_s=25.0),
    Scenario("accel", "full-power level acceleration, then idle deceleration", ("f16", "c172x"), 100.0, _accel),
    Scenario("takeoff", "take-off roll from standstill, rotation, climb-out, level off", ("c172x",), 90.0,
             _takeoff, min_duration_s=40.0),
    Scenario("rollrev", "fast roll reversals (f16 +-80 deg, c172x +-45 deg) at constant altitude",
             ("f16", "c172x"), 60.0, _rollrev),
    Scenario("turbulence", "straight and level in moderate Dryden turbulence (15 m/s wind at 20 ft)",
             ("c172x", "f16"), 100.0, _turbulence),
)}


def get_scenario(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; expected one of {', '.join(SCENARIOS)} (gyrovert sim --list)")
    return SCENARIOS[name]
