"""gyrovert's I/O edge: everything that reads samples in and writes results out, converting units and
frames once, at the edge, into the SI sample table (``samples.ImuTable``) the estimator takes.

- ``live/``: the MAVLink link to an autopilot (in: IMU and aiding; out: ATTITUDE and diagnostics)
- ``logs/``: readers of recorded autopilot logs (DataFlash, tlog, ULog, the CSV contract)
- ``files/``: the CSV contract, JSON, TOML configuration, the BROAD benchmark's files
- ``analysis/``: comparing and scoring estimates, reports, the Allan-deviation figure
- ``cli/``: the ``gyrovert`` command line (argument parsing only; the work is in the packages above)

It imports ``estimator`` and nothing else of the project.
"""
