"""How many CPU cores this process may run on: the one count every default thread or worker number
uses (MuJoCo's step pool, the PPO update's torch threads, backend worker processes)."""

from __future__ import annotations

import os


def usable_cores() -> int:
    """Cores this process may be scheduled on (its CPU affinity, e.g. under ``taskset`` or a
    container's cpuset), else the machine's count; at least 1."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1
