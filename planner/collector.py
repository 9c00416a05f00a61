"""Python's cyclic garbage collector held off while a plan's time runs.

A full collection walks every object the process holds: with maze512's
collision world loaded about 127,000 of them, 60 - 100 ms on a 2-core
machine, which no time limit has room for.  A plan makes next to no cyclic
garbage (161 objects in a 5 s maze512 plan), so the collector rests while one
runs, in the planning worker (planner.pipeline.plan) and in the caller waiting
for it (planner.pool_client.solve), and is as it was after the last of them.
"""

from __future__ import annotations

import contextlib
import gc
import threading

_lock = threading.Lock()
_held = 0  # plans running or waited for in this process
_was_enabled = True


@contextlib.contextmanager
def collector_held():
    """No automatic collection inside the block (nor inside any other thread's, while one runs); the caller's
    setting back after the last."""
    global _held, _was_enabled
    with _lock:
        if _held == 0:
            _was_enabled = gc.isenabled()
            gc.disable()
        _held += 1
    try:
        yield
    finally:
        with _lock:
            _held -= 1
            if _held == 0 and _was_enabled:
                gc.enable()
