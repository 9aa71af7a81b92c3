"""Fly one suite manoeuvre on one airframe and record the truth at every IMU instant.

The loop of :func:`gyrovert.sim.flight.fly.fly`, for any airframe of :mod:`gyrovert.sim.flight.airframes`: the
pilot is the plane
autopilot (with the loop mode of :class:`gyrovert.sim.flight.manoeuvres.LoopCommand`) or the quadcopter pilot, and it
acts at every JSBSim step (at least 100 Hz for planes, 400 Hz for the quadcopter, whose rate loops need it).
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Iterator

import numpy as np

from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2
from gyrovert.sim.flight.airframes import Airframe
from gyrovert.sim.flight.autopilot import Autopilot, Command
from gyrovert.sim.flight.fly import Flight, _row, flight_from_record
from gyrovert.sim.flight.jsbsim_adapter import FlightState, JsbsimAircraft
from gyrovert.sim.flight.manoeuvres import LoopCommand, build_plan
from gyrovert.sim.flight.multicopter import QuadPilot
from gyrovert.sim.flight.scenarios import PhaseContext

__all__ = ["fly_manoeuvre", "PlanePilot"]


class PlanePilot:
    """:class:`gyrovert.sim.flight.autopilot.Autopilot`, plus the loop: elevator PI on the load factor, aileron
    keeping the
    wings level in the loop's plane."""

    def __init__(self, airframe: Airframe, dt_s: float, throttle0: float) -> None:
        self.ap = Autopilot(airframe.name, dt_s, throttle0, gains=airframe.gains)
        self.dt_s = dt_s
        self._i_n = 0.0

    def act(self, ac: JsbsimAircraft, s: FlightState, c: Command) -> None:
        aileron, elevator, rudder, throttle = self.ap.controls(s, c)
        if isinstance(c, LoopCommand):
            g = self.ap.g
            e_n = c.load_factor - s.load_factor
            self._i_n = min(max(self._i_n + 0.3 * g.kp_pitch * e_n * self.dt_s, -1.0), 1.0)
            elevator = -min(max(0.1 * g.kp_pitch * e_n + self._i_n, -1.0), 1.0)
            # wings level in the loop's plane: drive the body y axis's down component, sin(phi) cos(theta),
            # to zero along its gradient in roll (valid upright, inverted and through the vertical)
            y_down = math.sin(s.roll_rad) * math.cos(s.pitch_rad)
            p_cmd = -2.0 * y_down * math.cos(s.roll_rad) * math.cos(s.pitch_rad)
            aileron = min(max(g.kp_roll * (p_cmd - s.rates_rad_s[0]), -1.0), 1.0)
        else:
            self._i_n = -elevator
        ac.set_controls(aileron=aileron, elevator=elevator, rudder=rudder, throttle=throttle)
        if c.on_ground:
            ac.set_steering(rudder)


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """JSBSim's C++ loader prints to file descriptor 1 whatever its debug level (the F450: "INCOMPATIBLE
    CFG FILE", "Failed to tie property ..."; the p51d: "already defined"); keep the suite's table clean."""
    try:
        saved = os.dup(1)
    except OSError:  # no stdout at all
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def fly_manoeuvre(airframe: Airframe, manoeuvre: str, duration_s: float, rate_hz: float = 400.0,
                  progress: Callable[[float, float], None] | None = None) -> Flight:
    """Fly ``manoeuvre`` on ``airframe`` for ``duration_s``; the truth at ``rate_hz`` (the IMU's clock)."""
    if not (math.isfinite(rate_hz) and 20.0 <= rate_hz <= 2000.0):
        raise ValueError(f"rate_hz must be an IMU rate in [20, 2000] Hz, got {rate_hz!r}")
    plan = build_plan(airframe, manoeuvre, duration_s)
    quad = airframe.kind == "multicopter"
    substeps = max(1, math.ceil((400.0 if quad else 100.0) / rate_hz))
    period = 1.0 / rate_hz
    dt = period / substeps
    with _quiet_stdout():
        ac = JsbsimAircraft(airframe.name, dt)
        state = ac.initialise(altitude_m=plan.altitude_m, airspeed_m_s=plan.airspeed_m_s, on_ground=plan.on_ground,
                              trim=airframe.trim)
    if not (airframe.trim or quad):
        # ``propulsion/set-running`` leaves the p51d's engine dead (0 rpm, measured) when there is no
        # trim: start the engines the way the cockpit does, magnetos on both and the starter engaged
        # (the pc7's turbine and the pa28's engine run either way: same numbers, measured)
        ac.set_property("propulsion/magneto_cmd", 3.0)
        ac.set_property("propulsion/starter_cmd", 1.0)
        ac.set_controls(aileron=0.0, elevator=0.0, rudder=0.0, throttle=airframe.throttle0)
    pilot = QuadPilot(dt) if quad else PlanePilot(airframe, dt, ac.throttle)
    # settle before the record starts: the quadcopter spins its motors up from the initial condition,
    # the planes fly off the trim's transient (or, untrimmed, to level flight)
    first = plan.phases[0]
    ac.set_turbulence(0, 0.0)
    initial = PhaseContext(entry=state, start=state, t_in_phase_s=0.0)
    for _ in range(int(round(airframe.settle_s / dt))):
        cmd = first.command(state, initial)
        pilot.act(ac, state, cmd)
        state = ac.step()
    start = state

    n = int(round(plan.duration_s * rate_hz))
    rec = np.empty((n, 17))
    phases: list[tuple[str, float, float, bool]] = []
    t_end = 0.0
    k = 0
    t0 = state.t_s
    for phase in plan.phases:
        t_begin, t_end = t_end, t_end + phase.duration_s
        phases.append((phase.name, t_begin, t_end, phase.manoeuvre))
        entry = state
        ac.set_turbulence(*(phase.turbulence or (0, 0.0)))
        if not quad:
            ac.set_brakes(phase.brakes)
        while k < n and (k + 1) * period <= t_end + 1e-9:
            for _ in range(substeps):
                cmd = phase.command(state, PhaseContext(entry=entry, start=start,
                                                        t_in_phase_s=state.t_s - t0 - t_begin))
                pilot.act(ac, state, cmd)
                state = ac.step()
            rec[k] = _row((k + 1) * period, state)
            k += 1
            if progress is not None and k % 4000 == 0:
                progress(k * period, plan.duration_s)
    rec = rec[:k]
    if not np.isfinite(rec).all():
        raise RuntimeError(f"{airframe.name} {manoeuvre}: JSBSim produced a non-finite state")
    return flight_from_record(manoeuvre, airframe.name, rate_hz, rec, phases)


def load_factor_range(flight: Flight) -> tuple[float, float]:
    nf = np.linalg.norm(flight.specific_force_m_s2, axis=1) / STANDARD_GRAVITY_M_S2
    return float(nf.min()), float(nf.max())
