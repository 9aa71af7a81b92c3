"""Sensors: what the flight controller measures of the truth: the IMU error model, the magnetometer, airspeed and
GNSS."""
