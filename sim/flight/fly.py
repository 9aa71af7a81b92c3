"""Fly a scenario in JSBSim and record the truth at every IMU sample instant."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gyrovert.estimator import metrics, quaternion
from gyrovert.estimator.complementary import navigation_rate_ned_array
from gyrovert.sim.flight.autopilot import Autopilot
from gyrovert.sim.flight.jsbsim_adapter import LATITUDE_DEG, FlightState, JsbsimAircraft
from gyrovert.sim.flight.scenarios import PhaseContext, Scenario

__all__ = ["Flight", "fly"]


@dataclass(frozen=True)
class Flight:
    """The truth of one flight, one row per IMU sample instant (the sensor's own clock)."""

    scenario: str
    aircraft: str
    rate_hz: float
    t_s: np.ndarray
    q: np.ndarray
    """(N, 4) body FRD -> NED."""
    euler_rad: np.ndarray
    """(N, 3) roll, pitch, yaw."""
    gyro_rad_s: np.ndarray
    """(N, 3) true body rates."""
    specific_force_m_s2: np.ndarray
    """(N, 3) true specific force at the CG, body FRD."""
    vel_ned_m_s: np.ndarray
    airspeed_m_s: np.ndarray
    altitude_m: np.ndarray
    phases: list[tuple[str, float, float, bool]]
    """(name, t_start, t_end, is_manoeuvre) per phase."""
    latitude_deg: float = LATITUDE_DEG
    """Where it was flown (JSBSim's initial latitude): what an estimator given the GNSS position would know."""

    @property
    def manoeuvre_window_s(self) -> tuple[float, float]:
        man = [(a, b) for _, a, b, m in self.phases if m]
        return (min(a for a, _ in man), max(b for _, b in man)) if man else (self.t_s[0], self.t_s[-1])


def fly(scenario: Scenario, aircraft: str | None = None, duration_s: float | None = None, rate_hz: float = 400.0,
        progress: Callable[[float, float], None] | None = None) -> Flight:
    """Fly ``scenario`` (on its default aircraft unless given) for ``duration_s`` (its default unless given).

    JSBSim steps at the IMU rate (with sub-steps when that is below 100 Hz); the truth is recorded
    after each IMU period. ``progress(t_s, duration_s)`` is called now and then.
    """
    aircraft = aircraft or scenario.aircraft[0]
    if aircraft not in scenario.aircraft:
        raise ValueError(f"scenario {scenario.name} is flown with {', '.join(scenario.aircraft)}, not {aircraft!r}")
    duration = float(duration_s if duration_s is not None else scenario.default_duration_s)
    if not (math.isfinite(duration) and duration >= scenario.min_duration_s):
        raise ValueError(f"scenario {scenario.name} needs a duration of at least {scenario.min_duration_s:g} s, "
                         f"got {duration_s!r}")
    if not (math.isfinite(rate_hz) and 20.0 <= rate_hz <= 2000.0):
        raise ValueError(f"rate_hz must be an IMU rate in [20, 2000] Hz, got {rate_hz!r}")
    plan = scenario.build(aircraft, duration)
    substeps = max(1, math.ceil(100.0 / rate_hz))
    period = 1.0 / rate_hz
    ac = JsbsimAircraft(aircraft, period / substeps)
    state = ac.initialise(altitude_m=plan.altitude_m, airspeed_m_s=plan.airspeed_m_s, on_ground=plan.on_ground)
    start = state
    pilot = Autopilot(aircraft, period, ac.throttle)

    n = int(round(plan.duration_s * rate_hz))
    rec = np.empty((n, 17))
    phases: list[tuple[str, float, float, bool]] = []
    t_phase_end = 0.0
    k = 0
    t0 = state.t_s
    for phase in plan.phases:
        t_phase_start, t_phase_end = t_phase_end, t_phase_end + phase.duration_s
        phases.append((phase.name, t_phase_start, t_phase_end, phase.manoeuvre))
        entry = state
        ac.set_turbulence(*(phase.turbulence or (0, 0.0)))
        ac.set_brakes(phase.brakes)
        while k < n and (k + 1) * period <= t_phase_end + 1e-9:
            cmd = phase.command(state, PhaseContext(entry=entry, start=start, t_in_phase_s=state.t_s - t0 -
                                                    t_phase_start))
            aileron, elevator, rudder, throttle = pilot.controls(state, cmd)
            ac.set_controls(aileron=aileron, elevator=elevator, rudder=rudder, throttle=throttle)
            if cmd.on_ground:
                ac.set_steering(rudder)
            for _ in range(substeps):
                state = ac.step()
            rec[k] = _row((k + 1) * period, state)
            k += 1
            if progress is not None and k % 2000 == 0:
                progress(k * period, plan.duration_s)
    if progress is not None:
        progress(k * period, plan.duration_s)
    return flight_from_record(scenario.name, aircraft, rate_hz, rec[:k], phases)


def flight_from_record(scenario: str, aircraft: str, rate_hz: float, rec: np.ndarray,
                       phases: list[tuple[str, float, float, bool]]) -> Flight:
    """The :class:`Flight` of a record of :func:`_row` rows (one per IMU instant), with the IMU's truth rate from
    :func:`interval_rates`."""
    euler = rec[:, 1:4]
    q = quaternion.from_euler_array(euler[:, 0], euler[:, 1], euler[:, 2])
    return Flight(
        scenario=scenario, aircraft=aircraft, rate_hz=rate_hz, t_s=rec[:, 0].copy(), q=q, euler_rad=euler.copy(),
        gyro_rad_s=interval_rates(rec[:, 0], q, rec[:, 4:7], rec[:, 10:13]), specific_force_m_s2=rec[:, 7:10].copy(),
        vel_ned_m_s=rec[:, 10:13].copy(), airspeed_m_s=rec[:, 13].copy(), altitude_m=rec[:, 14].copy(),
        phases=phases)


def interval_rates(t_s: np.ndarray, q: np.ndarray, rates_rad_s: np.ndarray, vel_ned_m_s: np.ndarray,
                   latitude_deg: float = LATITUDE_DEG) -> np.ndarray:
    """The IMU's truth rate for each sample, against inertial space as a gyro measures it: the mean body rate over
    ``(t[k-1], t[k]]`` that turns the recorded truth attitude ``q[k-1]`` into ``q[k]`` (against the local NED
    frame, ``metrics.reference_rates_rad_s``), plus the NED frame's own rate in body axes, the Earth's and the
    transport rate of the velocity at ``latitude_deg`` (theory sec. 9, eq. 15); the first sample keeps JSBSim's rate.
    Why the interval: JSBSim's body rates read after a step lead the attitude it reports for that step by one
    step (``metrics.gyro_delay_s`` on the truth: -1.00 samples on every scenario, at 100 and 400 Hz), so that
    the perfect gyro integrated from the true start left the truth by up to 1.2 deg in the f16's roll reversal
    at 100 Hz (0.13 with the interval's rate): error every filter paid that no IMU makes. Why the Earth's
    rate: JSBSim flies over a rotating Earth (its NED velocity changes by the Coriolis acceleration, measured),
    so its gyro must see the rotation too (15 deg/h and, at 200 m/s, 6 deg/h more)."""
    out = np.array(rates_rad_s, dtype=float, copy=True)
    if len(t_s) > 1:
        out[1:] = metrics.reference_rates_rad_s(np.asarray(t_s, float), q)
    nav = navigation_rate_ned_array(vel_ned_m_s, latitude_deg)
    return out + quaternion.rotate_array(quaternion.conjugate_array(q), nav)


def _row(t: float, s: FlightState) -> list[float]:
    return [t, s.roll_rad, s.pitch_rad, s.yaw_rad, *s.rates_rad_s, *s.specific_force_m_s2, *s.vel_ned_m_s,
            s.airspeed_m_s, s.altitude_m, s.alpha_rad, s.beta_rad]
