"""Step functions for tests of the build's process pool (importable by its forkserver workers)."""

from __future__ import annotations

import os
import signal
import time


def sleep_step(spec: dict) -> dict:
    """Sleep ``spec["seconds"]``, then return the step's id."""
    time.sleep(spec.get("seconds", 0.0))
    return {"id": spec["id"]}


def die_step(spec: dict) -> dict:
    """Kill this worker process with SIGKILL after ``spec["seconds"]`` (as the OOM killer would)."""
    time.sleep(spec.get("seconds", 0.0))
    os.kill(os.getpid(), signal.SIGKILL)
    return {}
