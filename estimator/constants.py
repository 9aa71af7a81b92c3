"""Physical constants shared by the estimator (SI)."""

STANDARD_GRAVITY_M_S2 = 9.80665
"""Standard gravity g0 in m/s^2 (the paper's ``g``)."""
