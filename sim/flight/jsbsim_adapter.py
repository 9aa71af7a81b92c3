"""JSBSim behind an SI interface: the one place where JSBSim's units (ft, fps, kt, load factors) are converted.

Everything the rest of ``sim/`` sees is SI, body FRD and earth NED:

* attitude: ``attitude/phi-rad``, ``theta-rad``, ``psi-rad`` (body relative to local NED, ZYX);
* body rates: ``velocities/p-rad_sec``, ``q-``, ``r-`` (rad/s, FRD);
* specific force at the CG, body FRD: ``g0 * (accelerations/Nx, Ny, -Nz)`` (level flight reads
  ``(0, 0, -9.8)``; ``accelerations/udot`` and friends are velocity derivatives, not specific force);
* velocity over ground: ``velocities/v-north-fps`` / ``v-east-fps`` / ``v-down-fps``, true airspeed
  ``velocities/vtrue-fps``.

Facts measured with jsbsim 1.3.3: ``FGJSBBase().debug_lvl = 0`` before ``FGFDMExec`` silences the
banner; ``ic/lat-geod-deg`` and ``ic/long-gc-deg`` must be set before altitude and speed; then
``run_ic()``, ``propulsion/set-running = -1``, ``do_trim(1)`` (raises ``TrimFailureError``).
Controls: +elevator is nose down, +aileron rolls right, +rudder yaws left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gyrovert.estimator.constants import STANDARD_GRAVITY_M_S2

__all__ = ["FT_TO_M", "KT_TO_M_S", "LATITUDE_DEG", "FlightState", "JsbsimAircraft", "TrimError", "jsbsim_version"]

FT_TO_M = 0.3048
KT_TO_M_S = 1852.0 / 3600.0
LATITUDE_DEG = 47.0
"""Where the bench flies (geodetic, deg; longitude 8): a mid-latitude site, where the Coriolis acceleration
across a velocity is 0.73 of its polar value."""

# Properties read every step, in the order FlightState is built from them.
_READ = (
    "simulation/sim-time-sec",
    "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
    "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
    "accelerations/Nx", "accelerations/Ny", "accelerations/Nz",
    "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
    "velocities/vtrue-fps", "position/h-sl-ft", "position/h-agl-ft",
    "aero/alpha-rad", "aero/beta-rad",
)


class TrimError(RuntimeError):
    """JSBSim could not trim the aircraft at the requested initial condition."""


@dataclass(frozen=True, slots=True)
class FlightState:
    """The aircraft's true state after a step, SI units, body FRD / earth NED."""

    t_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rad_s: tuple[float, float, float]
    specific_force_m_s2: tuple[float, float, float]
    """At the CG, body FRD: what a perfect accelerometer there reads."""
    vel_ned_m_s: tuple[float, float, float]
    """Velocity over ground, NED."""
    airspeed_m_s: float
    """True airspeed."""
    altitude_m: float
    """Above sea level."""
    height_agl_m: float
    alpha_rad: float
    beta_rad: float

    @property
    def load_factor(self) -> float:
        """Normal load factor ``n`` (1 in level flight), from the specific force."""
        return -self.specific_force_m_s2[2] / STANDARD_GRAVITY_M_S2


def jsbsim_version() -> str:
    import jsbsim

    return str(getattr(jsbsim, "__version__", "unknown"))


class JsbsimAircraft:
    """One JSBSim aircraft, stepped at a fixed ``dt_s``, read and commanded in SI.

    ``aircraft`` is a model shipped inside the jsbsim wheel (``c172x``, ``f16``, ...).
    """

    def __init__(self, aircraft: str, dt_s: float) -> None:
        import jsbsim

        if not (isinstance(dt_s, int | float) and 0.0 < dt_s <= 0.05):
            raise ValueError(f"dt_s must be a time step in s, 0 < dt_s <= 0.05, got {dt_s!r}")
        jsbsim.FGJSBBase().debug_lvl = 0
        self._jsbsim = jsbsim
        self._fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
        self._fdm.set_debug_level(0)
        if not self._fdm.load_model(aircraft):
            raise ValueError(f"JSBSim has no aircraft model {aircraft!r}")
        self.aircraft = aircraft
        self.dt_s = float(dt_s)
        self._fdm.set_dt(self.dt_s)
        pm = self._fdm.get_property_manager()
        self._nodes = [pm.get_node(name) for name in _READ]

    # ---- initial condition -------------------------------------------------------------
    def initialise(self, *, altitude_m: float, airspeed_m_s: float, heading_deg: float = 0.0,
                   lat_deg: float = LATITUDE_DEG, lon_deg: float = 8.0, on_ground: bool = False,
                   trim: bool = True) -> FlightState:
        """Set the initial condition (calibrated airspeed), start the engines and trim.

        ``on_ground`` puts the aircraft at rest on the runway (altitude is the terrain's), with the
        engine running and the brakes set; otherwise it is trimmed in level flight.
        """
        f = self._fdm
        f["ic/lat-geod-deg"] = lat_deg  # before altitude and speed (measured: order matters)
        f["ic/long-gc-deg"] = lon_deg
        f["ic/psi-true-deg"] = heading_deg
        if on_ground:
            f["ic/terrain-elevation-ft"] = altitude_m / FT_TO_M
            f["ic/h-agl-ft"] = 0.0
            f["ic/vc-kts"] = 0.0
        else:
            f["ic/h-sl-ft"] = altitude_m / FT_TO_M
            f["ic/vc-kts"] = airspeed_m_s / KT_TO_M_S
            f["ic/gamma-deg"] = 0.0
        if not f.run_ic():
            raise TrimError(f"{self.aircraft}: JSBSim rejected the initial condition")
        f["propulsion/set-running"] = -1
        if on_ground:
            self.set_brakes(1.0)
            f["fcs/mixture-cmd-norm"] = 1.0
            if trim:
                self._trim(2)
        elif trim:
            self._trim(1)
        return self.state()

    def _trim(self, mode: int) -> None:
        try:
            self._fdm.do_trim(mode)
        except self._jsbsim.TrimFailureError as exc:
            raise TrimError(f"{self.aircraft}: trim failed ({exc})") from exc

    # ---- commands ------------------------------------------------------------------------
    def set_controls(self, *, aileron: float, elevator: float, rudder: float, throttle: float | None = None) -> None:
        """Normalised surface commands (``fcs/*-cmd-norm``); added to the trim JSBSim found."""
        f = self._fdm
        f["fcs/aileron-cmd-norm"] = aileron
        f["fcs/elevator-cmd-norm"] = elevator
        f["fcs/rudder-cmd-norm"] = rudder
        if throttle is not None:
            for i in range(self.engine_count):
                f[f"fcs/throttle-cmd-norm[{i}]"] = throttle

    def set_brakes(self, value: float) -> None:
        for side in ("left", "right"):
            self._fdm[f"fcs/{side}-brake-cmd-norm"] = value

    def set_property(self, name: str, value: float) -> None:
        """Any JSBSim property, in its own units (for inputs the methods here do not cover, e.g. per-motor
        commands of a multicopter)."""
        self._fdm[name] = value

    def set_steering(self, value: float) -> None:
        self._fdm["fcs/steer-cmd-norm"] = value

    @property
    def engine_count(self) -> int:
        return int(self._fdm.get_propulsion().get_num_engines())

    @property
    def throttle(self) -> float:
        return float(self._fdm["fcs/throttle-cmd-norm[0]"])

    @property
    def pitch_trim(self) -> float:
        return float(self._fdm["fcs/pitch-trim-cmd-norm"])

    def set_turbulence(self, severity: int, wind_20ft_m_s: float) -> None:
        """MIL-F-8785C / MIL-HDBK-1797 Dryden turbulence (``turb-type`` 3); severity 0 turns it off.

        ``severity`` is JSBSim's probability-of-exceedance index (3: moderate, 4: severe at altitude).
        """
        f = self._fdm
        f["atmosphere/turb-type"] = 3 if severity > 0 else 0
        f["atmosphere/turbulence/milspec/severity"] = float(severity)
        f["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = wind_20ft_m_s / FT_TO_M

    def set_wind_ned(self, north_m_s: float, east_m_s: float, down_m_s: float = 0.0) -> None:
        f = self._fdm
        f["atmosphere/wind-north-fps"] = north_m_s / FT_TO_M
        f["atmosphere/wind-east-fps"] = east_m_s / FT_TO_M
        f["atmosphere/wind-down-fps"] = down_m_s / FT_TO_M

    # ---- stepping ------------------------------------------------------------------------
    def step(self) -> FlightState:
        """Advance one ``dt_s`` and return the new state."""
        if not self._fdm.run():
            raise RuntimeError(f"{self.aircraft}: JSBSim stopped the simulation")
        return self.state()

    def state(self) -> FlightState:
        (t, phi, theta, psi, p, q, r, nx, ny, nz, vn, ve, vd, vt, h, hagl, alpha, beta) = (
            n.get_double_value() for n in self._nodes)
        g0 = STANDARD_GRAVITY_M_S2
        return FlightState(
            t_s=t,
            roll_rad=phi,
            pitch_rad=theta,
            yaw_rad=math.remainder(psi, 2.0 * math.pi),
            rates_rad_s=(p, q, r),
            specific_force_m_s2=(g0 * nx, g0 * ny, -g0 * nz),
            vel_ned_m_s=(vn * FT_TO_M, ve * FT_TO_M, vd * FT_TO_M),
            airspeed_m_s=vt * FT_TO_M,
            altitude_m=h * FT_TO_M,
            height_agl_m=hagl * FT_TO_M,
            alpha_rad=alpha,
            beta_rad=beta,
        )
