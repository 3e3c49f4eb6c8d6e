"""Set-up of a local cluster's worker processes (a Dask preload).

Ctrl-C in a terminal reaches every process of its group; the sweep's own process
handles it (cancels the tasks, writes the table, closes the cluster), so the workers
ignore it instead of each printing a traceback.
"""

from __future__ import annotations

import signal


def dask_setup(worker) -> None:  # noqa: ARG001 - the signature Dask calls
    """Ignore SIGINT in this worker process (the client stops the cluster)."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:      # not the main thread: nothing to do
        pass
