"""gyrovert's I/O edge: the CSV contract, the command line, and (as they land) MAVLink links and
log readers. Units are converted here, once, into the estimator's SI samples."""
