"""The virtual flight controller: a flight played over MAVLink as an autopilot would, and the attitude that comes
back scored."""
