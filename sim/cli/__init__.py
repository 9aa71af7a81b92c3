"""The commands of sim: ``gyrovert sim`` (with ``sim suite``) and ``gyrovert vfc``, found through the entry points."""
