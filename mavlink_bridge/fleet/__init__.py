"""``gyrovert fleet``: many flight logs on a Dask cluster, one Parquet table and one overview.

Each log is one ``dask.distributed`` task (:mod:`.task`) that hashes the file and runs the same
summary as ``gyrovert replay --report`` (:func:`gyrovert.mavlink_bridge.analysis.replay_file.replay_file`); the client
(:mod:`.runner`) gathers the rows into a Parquet table (:mod:`.table`), resumable by content hash, and
writes a Markdown + PNG overview (:mod:`.overview`). The command line is :mod:`.cli`.
"""
