"""gyrovert's SITL bench: JSBSim aircraft flown through accelerated manoeuvres, a seeded MEMS error model,
aiding (airspeed, GNSS velocity), the reference estimators, scoring, and the virtual flight controller
that plays any flight over MAVLink to the live bridge. It may import ``estimator`` and ``mavlink_bridge``;
nothing imports it (its commands are registered through the ``gyrovert.commands`` entry points)."""
