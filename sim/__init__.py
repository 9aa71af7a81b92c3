"""gyrovert's SITL bench: JSBSim aircraft, IMU error model, manoeuvres, scoring (being built)."""
