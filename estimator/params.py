"""Filter parameters: what the user sets, declared once, validated at construction.

Each field documents its unit, default and the equation it comes from. Bad values raise
``ValueError`` saying what was expected. Derived numbers (the resolved ``tau``) are computed here,
not stored twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .constants import STANDARD_GRAVITY_M_S2
from .tuning import optimal_tau_s, tilt_sigma_rad

__all__ = ["FilterParams", "DEFAULT_TAU_S"]

# fields that must be finite and > 0, and finite and >= 0 (the rest are checked one by one below)
_POSITIVE = (
    "max_gap_s", "hold_gap_s", "gravity_m_s2", "tau_min_s", "tau_max_s", "adapt_rate_floor_rad_s", "stats_window_s",
    "bias_limit_rad_s", "rest_window_s", "rest_gyro_threshold_rad_s", "rest_accel_threshold_m_s2",
    "bias_rest_tau_s", "rest_max_speed_m_s", "rest_max_tilt_change_rad", "gate_window_s",
    "gate_rate_threshold_rad_s", "gate_norm_threshold_m_s2", "gate_resume_angle_rad", "startup_tau_s",
    "aiding_timeout_s", "aiding_accel_tau_s",
    "heading_aiding_tau_s", "heading_window_s", "heading_aiding_ref_accel_m_s2", "turn_min_rate_rad_s",
    "turn_consistency", "gnss_vel_sigma_m_s", "gnss_innovation_gate"
)
_NON_NEGATIVE = (
    "min_accel_norm_m_s2", "adapt_gain_s", "rest_min_duration_s", "bias_motion_tau_s",
    "heading_min_dv_m_s", "turn_min_duration_s", "imu_scale_error", "gyro_bias_walk_rad_s_sqrt_s",
    "gyro_bias_sigma_rad_s", "accel_bias_walk_m_s2_sqrt_s"
)

DEFAULT_GNSS_MAX_LATENCY_S = 0.2
"""A raw GNSS receiver's velocity delay behind the IMU, at most (s): the data sheets' upper end (50-200 ms)."""
DEFAULT_ACCEL_BIAS_SIGMA_M_S2 = 0.1
"""The velocity observer's accelerometer-bias prior with a raw receiver's velocity (m/s^2): 10 mg, see
``FilterParams.accel_bias_sigma_m_s2``."""

OBSERVER_GYRO_NOISE_RAD_SQRT_S = 3e-4
"""The velocity observer's gyro noise density when ``gyro_arw_rad_sqrt_s`` is not given (rad/sqrt(s)):
0.017 deg/s/sqrt(Hz), the upper end of MEMS data sheets (ICM-42688 0.0028, BMI088 0.014, MPU-6000 0.005)."""
OBSERVER_ACCEL_NOISE_M_S_SQRT_S = 3e-3
"""The velocity observer's accelerometer noise density when ``accel_vrw_m_s_sqrt_s`` is not given
(m/s/sqrt(s)): 300 ug/sqrt(Hz), the upper end of MEMS data sheets (ICM-42688 70, BMI088 175, MPU-6000 400)."""

MAX_IMU_DELAY_S = 0.1
"""The longest ``imu_delay_s`` (s): the forward prediction holds the rate, good over a filter's few ms to tens of
ms; a longer lag is a timestamp offset, which the source should correct."""

DEFAULT_TAU_S = 2.0
"""Time constant used when neither ``tau_s`` nor both noise figures are given (s)."""


def _finite(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class FilterParams:
    """Parameters of :class:`~estimator.ComplementaryFilter`.

    The default filter is the gated one (inertial-frame low-pass, adaptive ``tau``, gate, bias estimation,
    aiding); ``plain=True`` runs exactly the paper's filter (eq. 8 in quaternions) and ignores every
    field marked *gated filter*.

    ``tau_s``: the plain filter uses it when given, else eq. (7) from the noise figures, else
    :data:`DEFAULT_TAU_S`. The gated filter adapts ``tau`` between ``tau_min_s`` and ``tau_max_s``;
    a given ``tau_s`` fixes it instead, and with noise figures eq. (7)'s ``tau*`` is its lower bound.
    """

    tau_s: float | None = None
    """Complementary-filter time constant ``tau`` in s (eq. 2): the accelerometer tilt is low-passed with
    ``1 / (1 + p tau)``, the gyro path high-passed with ``p tau / (1 + p tau)``. Per sample the gain is
    ``k = tau / (tau + T0)`` with that sample's own ``T0`` (eq. 8). Default None: the plain filter then takes
    eq. (7) from the noise figures, else 2.0 s; the gated filter adapts ``tau`` (given, it is fixed)."""

    gyro_arw_rad_sqrt_s: float | None = None
    """Gyro angle random walk ``N_ARW`` in rad/sqrt(s) (white rate-noise density). With
    ``accel_vrw_m_s_sqrt_s`` it sets ``tau`` by eq. (7) and the predicted error by eq. (6).
    Default: unknown (None). Convert datasheet units with :mod:`gyrovert.estimator.tuning`."""

    accel_vrw_m_s_sqrt_s: float | None = None
    """Accelerometer velocity random walk ``V_VRW`` in m/s/sqrt(s) (theory sec. 1). Default: None."""

    plain: bool = False
    """Run the paper's plain filter (eq. 8 in quaternions: no gate, no bias estimation, no aiding).
    Default False."""

    max_gap_s: float = 0.5
    """Longest step in s that is still integrated. A longer gap between timestamps (a lost link, a paused
    log) re-initialises the tilt from the accelerometer or holds it (see ``hold_gap_s``); a timestamp that
    jumps back by more than this (an autopilot reboot) re-initialises it; the heading is kept. Default 0.5 s."""

    hold_gap_s: float = 5.0
    """Longest gap in s across which the attitude may be held (not integrated). After a gap up to this long,
    the tilt is re-initialised from the accelerometer (less the airspeed's ``omega x v``, when known) if its
    norm says it is gravity alone (within ``gate_norm_threshold_m_s2``), and held otherwise: in a turn one
    sample points to the apparent vertical. After a longer gap it is always re-initialised; the heading is
    kept. Set it equal to ``max_gap_s`` to re-initialise after every gap. It is also the longest GNSS dropout
    coasted through on the gyro: by the velocity observer, and by the gated filter's velocity interval before
    the heading is first known. Default 5 s."""

    min_accel_norm_m_s2: float = 0.5
    """Below this specific-force norm in m/s^2 (free fall, a dead sensor) the accelerometer has
    no usable direction: the step is gyro-only. Default 0.5 m/s^2 (0.05 g)."""

    gravity_m_s2: float = STANDARD_GRAVITY_M_S2
    """Local gravity ``g`` in m/s^2, used by eqs. (6), (7), sec. 1 and the gate. Default 9.80665."""

    initial_gyro_bias_rad_s: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))
    """Gyro bias in rad/s (body FRD) subtracted from every gyro sample from the start; without it a bias
    ``b`` costs ``tau * b`` of tilt (eq. 5). The gated filter refines it. Default zero."""

    tau_min_s: float = 0.7
    """Gated filter: lower bound of the adaptive ``tau`` in s until the noise is known. Eq. (7)'s
    ``tau* = V_VRW / (g N_ARW)`` raises it: from the noise figures when given, else from the noise the filter
    measures itself at rest (the deviations of gyro and accelerometer from their rest means). Default 0.7 s."""

    tau_max_s: float = 8.0
    """Gated filter: upper bound of the adaptive ``tau`` in s (heavy translation). Default 8 s."""

    adapt_gain_s: float = 24.0
    """Gated filter: ``K = T_m / s`` of the adaptive law ``tau = sqrt(A K / (g (Omega + Omega_0)))``, eq. (7)
    generalised: ``T_m`` the duration of a typical acceleration (about 0.25 s), ``s`` the gyro's relative
    error (about 1 %). Default 24 s."""

    adapt_rate_floor_rad_s: float = math.radians(10.0)
    """Gated filter: ``Omega_0`` of the adaptive law, the floor of the gyro error level, rad/s.
    Default 10 deg/s."""

    stats_window_s: float = 10.0
    """Gated filter: averaging time of the RMS linear acceleration ``A`` and body rate ``Omega`` (s).
    Default 10 s."""

    bias_limit_rad_s: float = math.radians(2.0)
    """Gated filter: bound on the estimated gyro bias (each axis), rad/s. Default 2 deg/s."""

    rest_window_s: float = 0.5
    """Gated filter: averaging time of the rest detector's gyro and accelerometer means (s). Default 0.5 s."""

    rest_gyro_threshold_rad_s: float = math.radians(2.0)
    """Gated filter: rest needs the gyro within this of its mean (rad/s). Default 2 deg/s."""

    rest_accel_threshold_m_s2: float = 0.5
    """Gated filter: rest needs the accelerometer within this of its mean (m/s^2). Default 0.5."""

    rest_min_duration_s: float = 1.5
    """Gated filter: the rest criterion must hold this long before the bias is learnt (s). Default 1.5 s."""

    rest_max_tilt_change_rad: float = math.radians(0.1)
    """Gated filter: a rest period restarts when the accelerometer's mean direction has turned by more than
    this since it began (rad): a slow smooth rotation is motion, not gyro bias. Default 0.1 deg."""

    rest_max_speed_m_s: float = 2.0
    """Gated filter: no rest while airspeed or GPS speed exceeds this (m/s): a steady shallow turn looks
    still to the gyro and accelerometer, and its turn rate must not be learnt as bias. Default 2 m/s."""

    bias_rest_tau_s: float = 3.0
    """Gated filter: time constant with which the bias follows the mean gyro at rest (s). Default 3 s."""

    bias_motion_tau_s: float = 300.0
    """Gated filter: time constant of the in-motion bias estimate, an integral of the correction rate
    (s); 0 switches it off. Default 300 s."""

    gate_enabled: bool = True
    """Gated filter: switch the prolonged-acceleration gate on or off. Default on."""

    gate_window_s: float = 2.0
    """Gated filter: averaging time of the gate's statistics (s); the gate is inactive for the first
    three windows after initialisation. Default 2 s."""

    gate_rate_threshold_rad_s: float = math.radians(2.0)
    """Gated filter: the gate closes when the mean correction rate exceeds this (rad/s): a bounded,
    estimated gyro bias cannot need more, nor the gyro's scale error at an aircraft's rates. When
    ``imu_scale_error`` times the RMS body rate over ``gate_window_s`` is larger (a hand's 400 deg/s), that is
    the threshold. Default 2 deg/s."""

    gate_norm_threshold_m_s2: float = 0.5
    """Gated filter: the gate closes when the filtered specific force's norm differs from ``g`` by more
    than this on average (m/s^2); rotation cannot change that norm. The closed gate's recovery rule takes the
    acceleration to be over when the specific force (averaged over 0.1 s, against vibration) has been within
    half of this of ``g`` for ``gate_window_s``. Default 0.5 (about 5 % of g: an accelerometer's scale
    error, 1-2 % uncalibrated, stays inside half of it)."""

    gate_resume_angle_rad: float = math.radians(5.0)
    """Gated filter: the gate reopens when the filtered vertical is within this angle of the gyro's and
    the norm error below half its threshold (rad). Default 5 deg."""

    startup_tau_s: float = 0.2
    """Gated filter: right after initialisation ``tau`` is at most ``startup_tau_s + t`` (fast
    convergence at start-up), s. Default 0.2 s."""

    aiding_timeout_s: float = 1.0
    """Gated filter: airspeed older than this (s) is no longer used, nor velocity for the rest and motion tests;
    before the heading is first known the velocity interval runs on through a GNSS dropout up to
    ``hold_gap_s``, on the gyro. Velocity observer: none of its fixes accepted for this long stops it. The
    course alignment's window allows this or 2.5 fix intervals between two fixes, whichever is longer (a 1-Hz
    receiver). Default 1 s."""

    turn_vertical: bool = True
    """Gated filter, unaided: in a steady coordinated turn take the vertical from the rotation axis (which
    the accelerometer's norm and direction must confirm, see ``turn_consistency``). Default on."""

    turn_min_rate_rad_s: float = math.radians(2.0)
    """Gated filter: the smallest steady turn rate used for the turn vertical (rad/s). Default 2 deg/s."""

    turn_consistency: float = 0.01
    """Gated filter: the rotation axis is the vertical when the cosine of its angle to the mean specific force
    equals ``g / |f|`` within this, and ``|f|`` exceeds ``g`` by this fraction. Default 0.01."""

    turn_min_duration_s: float = 1.0
    """Gated filter: the steady-turn test must hold this long (s) before the rotation axis is used. Default 1 s."""

    heading_window_s: float = 2.0
    """Gated filter: with velocity aiding, the heading is measured over windows of this length (s): the
    specific force integrated over a window, turned into NED, must match the window's velocity change.
    Default 2 s."""

    heading_min_dv_m_s: float = 1.0
    """Gated filter: a window is used for the heading when its horizontal velocity change exceeds this
    (m/s, about seven times the noise of a difference of two GPS velocities); the first such window aligns the
    heading, which starts unknown; 0 switches heading from velocity off (the gyro's heading is then trusted).
    Default 1 m/s."""

    heading_aiding_tau_s: float = 4.0
    """Gated filter: time constant of the heading correction once aligned (s), at a horizontal acceleration of
    ``heading_aiding_ref_accel_m_s2``; it scales with ``(a_ref / a_h)^2``, since the measurement's information
    grows with the acceleration squared. Default 4 s."""

    heading_aiding_ref_accel_m_s2: float = 5.0
    """Gated filter: the horizontal acceleration at which the heading correction has time constant
    ``heading_aiding_tau_s`` (m/s^2). Default 5 m/s^2 (a 27-degree turn)."""

    aiding_accel_tau_s: float = 0.2
    """Gated filter: low-pass time constant of the accelerations differentiated from airspeed and
    velocity (s). Default 0.2 s."""

    gnss_max_latency_s: float | None = None
    """Gated filter and velocity observer: the longest delay of a GNSS velocity behind the IMU (s); the
    observer's latency prior is half of it, sigma the same. None: from the source. A raw receiver's velocity
    (the Python API's arrays, a DataFlash GPS message): 0.2 s, the receivers' data sheets' upper end (50-200 ms
    is usual). The autopilot's own velocity estimate (GLOBAL_POSITION_INT, PX4's vehicle_local_position: its
    EKF predicts its output to the current IMU time, the receiver's delay compensated inside): the MAVLink
    readers and the bridge set 0.02 s, the IMU sample or two it is attached to. The heading recovery rule
    allows this times the window's change of acceleration for the shift of a late fix. Default None."""

    velocity_observer: bool = True
    """Gated filter: with GNSS velocity, fuse it in the velocity-aided observer (an error-state Kalman filter
    on attitude, velocity, gyro bias, GNSS latency and accelerometer bias: estimator/velocity_observer.py,
    theory sec. 6) once the
    heading is aligned; False keeps the gated filter's own velocity aiding alone. Needs
    ``heading_min_dv_m_s > 0`` (an observer started on an unknown heading would linearise about a wrong
    one). Default True."""

    gnss_vel_sigma_m_s: float = 0.3
    """Velocity observer, yaw Gaussian sum and the gated filter's velocity tests: 1-sigma noise of a GNSS
    horizontal velocity in flight (m/s; vertical twice that). The heading windows' and the aided norm test's
    thresholds stand above the noise it implies. It is a floor for the observer: when its normalised innovations
    show a noisier receiver it scales the variance up, to four times this at most (twice the sigma). Default
    0.3 m/s: a u-blox M8/M9 reports 0.05-0.2 static and more in flight; ArduPilot's EKF3 uses the same 0.3
    (EK3_VELNE_M_NSE)."""

    imu_scale_error: float = 0.01
    """Velocity observer and the gated filter's gate: scale-factor plus misalignment uncertainty of the
    calibrated IMU (fraction): the size of the rate error ``|k omega| / |omega|`` and of the specific-force error
    ``k |f|``. The gyro's three scale factors are states (prior ``gyro_scale_sigma``, from this by default); the
    specific-force error is treated as noise correlated over 1 s; the gate allows the correction rate ``k``
    times the RMS body rate (see ``gate_rate_threshold_rad_s``). 0 says the IMU is exactly calibrated. Default
    0.01: MEMS data sheets give +-0.5 % sensitivity and +-0.5-1 % cross-axis after calibration (an uncalibrated
    part, +-2-3 %: set it so)."""

    imu_delay_s: float = 0.0
    """The output: how long the IMU's samples lag the motion they measure (s), the group delay of its digital
    low-pass filters and its transport. The attitude returned (``q`` and the angles) is predicted forward over it
    with the sample's bias-corrected rate, ``q exp(omega d / 2)`` (theory sec. 7); the state, the gate and the
    aiding stay at the sample's own time. Why: a filter cannot see a delay that gyro and accelerometer share, and
    its estimate trails the motion by it (BROAD's IMU: 0.69 samples, 2.4 ms, behind the optical reference; on a
    hand's 300 deg/s that is 0.7 deg). Where it comes from: the IMU data sheet's filter delay, or measured
    against a reference (:func:`gyrovert.estimator.metrics.gyro_delay_s`); the BROAD reader declares its
    IMU's, measured on the TUNE trials. At most 0.1 s (longer is a clock offset: correct the timestamps).
    Default 0: nothing declared."""

    latitude_deg: float | None = None
    """Velocity observer: the flight's geodetic latitude (deg, north positive), for the Earth's rotation and the
    transport rate (theory sec. 9, eq. 15). A GNSS velocity is over the rotating Earth, so it changes by the
    Coriolis and transport accelerations ``-(2 Omega + omega_en) x v`` besides the specific force and gravity,
    and a gyro measures the rate against inertial space, ``Omega + omega_en`` more than the rate against the
    local NED frame. At 200 m/s and 47 deg that acceleration is 0.03 m/s^2 across the velocity, which an
    observer that leaves it out reads as 0.17 deg of tilt (or accelerometer bias); at 20 m/s, a tenth of it.
    None: a flat, non-rotating Earth (what VQF and Fusion assume, and the default). Where it comes from: the
    GNSS position (a flight covers a fraction of a degree), -89 to 89. Not for a simulator that flies
    over a non-rotating Earth."""

    gyro_bias_walk_rad_s_sqrt_s: float = 3e-5
    """Velocity observer: random walk of the gyro bias (rad/s/sqrt(s)). Default 3e-5: a bias instability of
    5 deg/h (2.4e-5 rad/s) wandering over 1 s to a minute, the MEMS data sheets' range."""

    gyro_bias_sigma_rad_s: float = math.radians(0.1)
    """Velocity observer (and the gate's predicted gyro error): 1-sigma of each gyro bias axis at its start when no
    rest has measured the bias (a start in flight), rad/s; never more than a third of ``bias_limit_rad_s``.
    Default 0.1 deg/s: what an autopilot's stream (RAW_IMU, HIGHRES_IMU, a DataFlash or ULog IMU) keeps of a MEMS
    gyro's offset after its calibration at boot and the warm-up since. Measured in flight by the autopilot's own
    EKF on the ArduPilot logs in ``flight_logs/`` (NKF1 GX-GZ): 0.02-0.05 deg/s on the hexacopter, 0.07-0.15 on
    the plane, 0.08 RMS over the six axes. Why it matters: in a steady turn the bias is barely observable from
    velocity and the tilt with it, so a start there is as good as this prior (the Cramer-Rao bound on the tilt
    10 s after a start in f16/turn60/1's 60-deg turn, a perfect IMU otherwise: 4-5 deg with 0.3 deg/s, 1.6 with
    0.1). An uncalibrated part (a raw sensor on a bench, no boot calibration: ICM-42688 +-0.5 deg/s, BMI088
    +-1 deg/s) wants 0.3-0.5; ArduPilot's EKF3 starts from 0.5 at a ground alignment, where a rest measures it
    within seconds."""

    accel_bias_sigma_m_s2: float | None = None
    """Velocity observer: 1-sigma prior of each accelerometer bias axis (m/s^2); 0 keeps the bias out of the
    observer; the estimate is bounded at 4 sigma. None: from the velocity's source. A raw receiver's velocity
    (the Python API's arrays, a DataFlash GPS message): 0.1 (10 mg; a consumer MEMS part's offset is +-20 mg
    before calibration and a few mg after, ICM-42688 and BMI088 data sheets; PX4's EKF2_ABIAS_INIT is 0.2).
    The autopilot's own velocity estimate (GLOBAL_POSITION_INT, vehicle_local_position): 0, set by the
    MAVLink readers and the bridge, because that velocity was integrated with the autopilot's own attitude,
    and a bias fitted to it learns the autopilot's tilt error (ArduPlane SITL: 0.397 -> 0.487 deg with it).
    Default None."""

    gyro_scale_sigma: float | None = None
    """Velocity observer: 1-sigma prior of each gyro scale-factor error (fraction; the observer estimates the
    three, bounded at 4 sigma); 0 keeps them out. None: from the velocity's source, like
    ``accel_bias_sigma_m_s2``. A raw receiver's velocity: ``imu_scale_error / sqrt(3)`` per axis
    (``imu_scale_error`` is the size of the whole rate error). The autopilot's own velocity estimate: 0, for the
    same reason as the accelerometer bias: scale factors fitted to a velocity integrated with the autopilot's
    attitude learn the autopilot's errors (ArduPlane SITL: 0.276 -> 0.377 deg with them, ArduCopter 0.271 ->
    0.277; the suite's raw-receiver flights 109 -> 111 of 140 on target). Default None."""

    accel_bias_walk_m_s2_sqrt_s: float = 1e-4
    """Velocity observer: random walk of the accelerometer bias (m/s^2/sqrt(s)). Default 1e-4: a bias
    instability of 50 ug (5e-4 m/s^2, the data sheets' class) wandering over tens of seconds; PX4's
    EKF2_ACC_B_NOISE (3e-3 m/s^3 per 10-ms step) is 3e-4."""

    gnss_innovation_gate: float = 5.0
    """Velocity observer: a fix whose normalised innovation exceeds this many sigmas is rejected; none
    accepted for ``aiding_timeout_s`` stops the observer (the gated filter re-aligns, the observer restarts).
    Default 5, ArduPilot EKF3's EK3_VEL_I_GATE."""

    def __post_init__(self) -> None:
        if self.tau_s is not None and not (_finite(self.tau_s) and self.tau_s > 0.0):
            raise ValueError(f"tau_s must be a finite time constant > 0 in seconds (or None), got {self.tau_s!r}")
        for name in ("gyro_arw_rad_sqrt_s", "accel_vrw_m_s_sqrt_s"):
            value = getattr(self, name)
            if value is not None and not (_finite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite noise figure > 0 (or None), got {value!r}")
        if (self.gyro_arw_rad_sqrt_s is None) != (self.accel_vrw_m_s_sqrt_s is None):
            raise ValueError(
                "give both gyro_arw_rad_sqrt_s and accel_vrw_m_s_sqrt_s (eq. 7 needs the two), or neither"
            )
        if self.gyro_scale_sigma is not None and not (_finite(self.gyro_scale_sigma) and self.gyro_scale_sigma >= 0.0):
            raise ValueError(f"gyro_scale_sigma must be a finite scale-factor sigma >= 0, a fraction (or None: from "
                             f"the source), got {self.gyro_scale_sigma!r}")
        if self.accel_bias_sigma_m_s2 is not None and not (_finite(self.accel_bias_sigma_m_s2)
                                                           and self.accel_bias_sigma_m_s2 >= 0.0):
            raise ValueError(f"accel_bias_sigma_m_s2 must be a finite bias sigma >= 0 in m/s^2 (or None: from the "
                             f"source), got {self.accel_bias_sigma_m_s2!r}")
        if self.gnss_max_latency_s is not None and not (_finite(self.gnss_max_latency_s)
                                                        and self.gnss_max_latency_s > 0.0):
            raise ValueError(f"gnss_max_latency_s must be a finite delay > 0 in seconds (or None: from the source), "
                             f"got {self.gnss_max_latency_s!r}")
        if self.latitude_deg is not None and not (_finite(self.latitude_deg) and abs(self.latitude_deg) <= 89.0):
            raise ValueError(f"latitude_deg must be the flight's latitude in degrees, -89 to 89 (or None: a flat, "
                             f"non-rotating Earth), got {self.latitude_deg!r}")
        if not (_finite(self.imu_delay_s) and 0.0 <= self.imu_delay_s <= MAX_IMU_DELAY_S):
            raise ValueError(f"imu_delay_s must be the IMU's output delay in seconds, 0 to {MAX_IMU_DELAY_S} (a "
                             f"longer one is a clock offset: correct the timestamps), got {self.imu_delay_s!r}")
        for name in _POSITIVE:
            value = getattr(self, name)
            if not (_finite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in _NON_NEGATIVE:
            value = getattr(self, name)
            if not (_finite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        for name in ("plain", "gate_enabled", "turn_vertical", "velocity_observer"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.hold_gap_s < self.max_gap_s:
            raise ValueError(f"hold_gap_s ({self.hold_gap_s}) must not be shorter than max_gap_s ({self.max_gap_s})")
        if self.tau_min_s > self.tau_max_s:
            raise ValueError(f"tau_min_s ({self.tau_min_s}) must not exceed tau_max_s ({self.tau_max_s})")
        bias = self.initial_gyro_bias_rad_s
        if not (isinstance(bias, tuple | list) and len(bias) == 3 and all(_finite(b) for b in bias)):
            raise ValueError(f"initial_gyro_bias_rad_s must be three finite rates in rad/s, got {bias!r}")
        object.__setattr__(self, "initial_gyro_bias_rad_s", tuple(float(b) for b in bias))

    @property
    def noise_known(self) -> bool:
        """True when both noise figures are given, so eqs. (6) and (7) apply."""
        return self.gyro_arw_rad_sqrt_s is not None and self.accel_vrw_m_s_sqrt_s is not None

    @property
    def observer_gyro_noise_rad_sqrt_s(self) -> float:
        """The velocity observer's gyro noise density: ``gyro_arw_rad_sqrt_s`` when given, else
        :data:`OBSERVER_GYRO_NOISE_RAD_SQRT_S`."""
        return self.gyro_arw_rad_sqrt_s if self.gyro_arw_rad_sqrt_s is not None else OBSERVER_GYRO_NOISE_RAD_SQRT_S

    @property
    def observer_accel_noise_m_s_sqrt_s(self) -> float:
        """The velocity observer's accelerometer noise density: ``accel_vrw_m_s_sqrt_s`` when given, else
        :data:`OBSERVER_ACCEL_NOISE_M_S_SQRT_S`."""
        return self.accel_vrw_m_s_sqrt_s if self.accel_vrw_m_s_sqrt_s is not None else OBSERVER_ACCEL_NOISE_M_S_SQRT_S

    @property
    def adaptive_tau(self) -> bool:
        """True when the gated filter adapts ``tau`` (no fixed ``tau_s`` given)."""
        return not self.plain and self.tau_s is None

    @property
    def effective_tau_min_s(self) -> float:
        """Lower bound of the adaptive ``tau``: ``tau_min_s``, raised to eq. (7)'s ``tau*`` when the noise is given."""
        if self.noise_known:
            return min(max(self.tau_min_s, self.resolved_tau_s), self.tau_max_s)
        return self.tau_min_s

    @property
    def resolved_gnss_max_latency_s(self) -> float:
        """``gnss_max_latency_s``, or a raw receiver's :data:`DEFAULT_GNSS_MAX_LATENCY_S` when not given."""
        return float(self.gnss_max_latency_s) if self.gnss_max_latency_s is not None else DEFAULT_GNSS_MAX_LATENCY_S

    @property
    def resolved_gyro_bias_sigma_rad_s(self) -> float:
        """``gyro_bias_sigma_rad_s``, at most a third of ``bias_limit_rad_s`` (what the bound leaves possible)."""
        return min(float(self.gyro_bias_sigma_rad_s), self.bias_limit_rad_s / 3.0)

    @property
    def resolved_accel_bias_sigma_m_s2(self) -> float:
        """``accel_bias_sigma_m_s2``, or a raw receiver's :data:`DEFAULT_ACCEL_BIAS_SIGMA_M_S2` when not given."""
        s = self.accel_bias_sigma_m_s2
        return float(s) if s is not None else DEFAULT_ACCEL_BIAS_SIGMA_M_S2

    @property
    def resolved_gyro_scale_sigma(self) -> float:
        """``gyro_scale_sigma``, or a raw receiver's ``imu_scale_error / sqrt(3)`` when not given."""
        s = self.gyro_scale_sigma
        return float(s) if s is not None else self.imu_scale_error / math.sqrt(3.0)

    @property
    def resolved_tau_s(self) -> float:
        """The plain filter's ``tau`` (and the gated filter's when fixed), in s (see the class docstring)."""
        if self.tau_s is not None:
            return float(self.tau_s)
        if self.noise_known:
            return optimal_tau_s(self.accel_vrw_m_s_sqrt_s, self.gyro_arw_rad_sqrt_s, self.gravity_m_s2)
        return DEFAULT_TAU_S

    @property
    def predicted_tilt_sigma_rad(self) -> float:
        """Eq. (6) at the resolved ``tau`` (white noise, static): NaN when the noise is not given."""
        if not self.noise_known:
            return math.nan
        return tilt_sigma_rad(self.resolved_tau_s, self.accel_vrw_m_s_sqrt_s, self.gyro_arw_rad_sqrt_s,
                              self.gravity_m_s2)
