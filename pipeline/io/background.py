"""Helpers for the output threads that run beside the tracker (bag recorder, live publishers)."""
from __future__ import annotations

import os
import threading


def lowest_priority() -> None:
    """The calling thread at nice 19 (Linux gives each thread its own priority), where the
    platform allows it: on a robot whose cores the tracker keeps busy, an output thread then
    takes their idle moments instead of the tracker's time."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass
