"""The streaming 9-axis filter: the tilt filter, then the magnetometer heading stage, one sample at a time.

A thin wrapper: :class:`~estimator.ComplementaryFilter` gives the attitude, :class:`~estimator.heading.HeadingFilter`
turns it about the NED vertical so that its heading follows the magnetometer. Roll and pitch are the tilt
filter's, unchanged; :func:`gyrovert.estimator.estimate` with ``mag=`` gives the same numbers for a whole record.
"""

from __future__ import annotations

from .complementary import ComplementaryFilter
from .heading import HeadingDiagnostics, HeadingFilter, HeadingParams, HeadingState
from .params import FilterParams
from .quaternion import to_euler
from .types import R_QW, R_STATUS, R_YAW, Attitude, FilterState, ImuSample, Status

__all__ = ["NineAxisFilter", "with_heading"]

_tuple_new = tuple.__new__


def with_heading(att: Attitude, q: tuple[float, float, float, float]) -> Attitude:
    """``att`` with its quaternion replaced by ``q`` (the same tilt, another heading) and its yaw recomputed;
    roll, pitch, rates and diagnostics are kept as they are."""
    v = list(att)
    v[R_QW:R_QW + 4] = q
    v[R_YAW] = to_euler(*q)[2]
    return _tuple_new(Attitude, v)


class NineAxisFilter:
    """Gyro, accelerometer and magnetometer: ``update(t_s, gyro, accel, mag=...)`` -> :class:`Attitude`.

    ``mag``: body FRD, any unit, None (or NaN) at samples without a new measurement; the heading then holds on
    the gyro (or on the GNSS velocity the tilt filter fuses). :attr:`heading` is the last sample's
    :class:`~estimator.heading.HeadingDiagnostics` (source, disturbance flag, learned field norm and dip).
    """

    def __init__(self, params: FilterParams | None = None, heading_params: HeadingParams | None = None, *,
                 backend: str | None = None) -> None:
        self.tilt = ComplementaryFilter(params, backend=backend)
        self.heading_filter = HeadingFilter(heading_params)
        self.heading: HeadingDiagnostics | None = None

    @property
    def state(self) -> tuple[FilterState, HeadingState]:
        return self.tilt.state, self.heading_filter.state

    @state.setter
    def state(self, value: tuple[FilterState, HeadingState]) -> None:
        if not (isinstance(value, tuple) and len(value) == 2):
            raise ValueError("state must be a (FilterState, HeadingState) pair, as read from .state")
        self.tilt.state, self.heading_filter.state = value

    def reset(self) -> None:
        self.tilt.reset()
        self.heading_filter.reset()
        self.heading = None

    def update(self, t_s: float, gyro_rad_s, accel_m_s2, *, mag=None, airspeed_m_s: float | None = None,
               vel_ned_m_s=None) -> Attitude:
        att = self.tilt.update(t_s, gyro_rad_s, accel_m_s2, airspeed_m_s=airspeed_m_s, vel_ned_m_s=vel_ned_m_s)
        gnss = bool(att[R_STATUS] & Status.AIDED_VELOCITY)
        q, self.heading = self.heading_filter.update(t_s, att.q, att.rates_rad_s, mag, gnss)
        return with_heading(att, q)

    def update_sample(self, sample: ImuSample) -> Attitude:
        return self.update(sample.t_s, sample.gyro_rad_s, sample.accel_m_s2, mag=sample.mag_gauss,
                           airspeed_m_s=sample.airspeed_m_s, vel_ned_m_s=sample.vel_ned_m_s)
