"""Preload of the embedded LocalCluster's workers (``LocalCluster(preload=[this module])``).

A Ctrl-C in a terminal reaches every process of the foreground group. The client then
writes the table and closes the cluster; the workers leave that to it instead of dying
with a KeyboardInterrupt traceback each. Restarted workers run this again.
"""

from __future__ import annotations

import signal
import threading
from typing import Any


def dask_setup(worker: Any) -> None:
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
