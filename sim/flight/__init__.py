"""Flight: JSBSim behind an SI interface, the airframes, the manoeuvres and the pilots that fly them, and the
recorded truth."""
