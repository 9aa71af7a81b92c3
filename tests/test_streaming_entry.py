"""The streaming filter's compiled entry points (estimator/_entry.py): the packed buffer holds exactly the
coefficients, and rows of any dtype, rank, length or strides get the pure-Python kernel's numbers (the fast
entry point takes float64 rows only; everything else must go the general way, never be misread)."""

import math

import numpy as np
import pytest

from gyrovert.estimator import ComplementaryFilter, FilterParams, _compiled, _entry
from gyrovert.estimator.complementary import coefficients, initial_state_vector

pytest.importorskip("numba")


@pytest.mark.parametrize("params", [FilterParams(), FilterParams(tau_s=0.7, plain=True),
                                    FilterParams(tau_s=1.5, gate_enabled=False, turn_vertical=False)])
def test_buffer_holds_the_coefficients_and_sigma(params):
    c = coefficients(params)
    buf = _entry.pack(initial_state_vector(params), c, params.predicted_tilt_sigma_rad)
    assert len(buf) == _entry.BUFFER_SIZE
    assert _entry.coefficients_of(buf) == c
    assert [type(v) for v in _entry.coefficients_of(buf)] == [type(v) for v in c]
    compiled = _compiled.compiled("numba").coefficients_of(np.array(buf))  # the generated, field by field
    assert tuple(compiled) == tuple(c) and [type(v) for v in compiled] == [type(v) for v in c]
    sigma = params.predicted_tilt_sigma_rad
    assert buf[_entry.SIGMA_SLOT] == sigma or (math.isnan(sigma) and math.isnan(buf[_entry.SIGMA_SLOT]))


def _rows(kind: str, gyro: np.ndarray, accel: np.ndarray):
    """The same sample as rows of another kind."""
    if kind == "float64":
        return gyro, accel
    if kind == "strided":  # rows of Fortran-ordered arrays: not contiguous
        return np.asfortranarray(np.vstack([gyro, gyro]))[0], np.asfortranarray(np.vstack([accel, accel]))[0]
    if kind == "float32":
        return gyro.astype(np.float32), accel.astype(np.float32)
    if kind == "int64":
        return np.round(gyro * 100).astype(np.int64), np.round(accel).astype(np.int64)
    if kind == "2-D":
        return gyro[None, :], accel[None, :]
    if kind == "two values":
        return gyro[:2], accel
    if kind == "big-endian":
        return gyro.astype(">f8"), accel.astype(">f8")
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["float64", "strided", "float32", "int64", "2-D", "two values", "big-endian"])
def test_any_row_gives_the_python_kernels_numbers(kind):
    rng = np.random.default_rng(3)
    filters = [ComplementaryFilter(backend=b) for b in ("python", "numba")]
    for i in range(300):
        gyro = rng.normal(0.0, 0.2, 3)
        accel = np.array([0.0, 0.0, -9.81]) + rng.normal(0.0, 0.5, 3)
        g, a = _rows(kind, gyro, accel)
        airspeed = 20.0 + i * 0.01 if i % 10 == 0 else None
        py, nb = (f.update(i * 0.0025, g, a, airspeed_m_s=airspeed) for f in filters)
        np.testing.assert_allclose(np.array(py, dtype=float), np.array(nb, dtype=float), rtol=0, atol=1e-12,
                                   equal_nan=True)
        assert type(nb.diagnostics.status) is int
    assert filters[1].state.samples_used == filters[0].state.samples_used
