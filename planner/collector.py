"""Python's cyclic garbage collector held off while a plan's time runs.

A full collection walks every object the process holds: with maze512's
collision world loaded about 127,000 of them, 60 - 100 ms on a 2-core
machine, which no time limit has room for.  A plan makes next to no cyclic
garbage (161 objects in a 5 s maze512 plan), so the collector rests while one
runs, in the planning worker (planner.pipeline.plan) and in the caller waiting
for it (planner.pool_client.solve), and is as it was after the last of them.
Where plans overlap without a break (a busy service's threads), a plan that
ends after HOLD_MAX s of holding collects once, so that garbage stays bounded.
"""

from __future__ import annotations

import contextlib
import gc
import threading
import time

#: seconds the collector may rest without a break before the end of a plan collects (others may be running)
HOLD_MAX = 30.0

_lock = threading.Lock()
_held = 0  # plans running or waited for in this process
_was_enabled = True
_since = 0.0  # time.monotonic() of the hold's start, or of its last collection


@contextlib.contextmanager
def collector_held():
    """No automatic collection inside the block (nor inside any other thread's, while one runs); the caller's
    setting back after the last."""
    global _held, _was_enabled, _since
    with _lock:
        if _held == 0:
            _was_enabled = gc.isenabled()
            gc.disable()
            _since = time.monotonic()
        _held += 1
    try:
        yield
    finally:
        collect = False
        with _lock:
            _held -= 1
            if _held == 0:
                if _was_enabled:
                    gc.enable()
            elif _was_enabled and time.monotonic() - _since > HOLD_MAX:
                collect, _since = True, time.monotonic()
        if collect:
            gc.collect()
