"""numba's threading layer: chosen by entry points, never on import, and shared safely by
several Python threads of one process.

Entry points (the `navdata` command, the gymnasium env constructors, the generation,
evaluation and replay tasks) call `set_threading()`; a program that embeds navdata may call
`set_threading(layer)` itself first, or set ``NUMBA_THREADING_LAYER``. navdata's default is
numba's `workqueue` layer: fork-safe, and it holds up on a machine shared with other jobs,
where OpenMP's spin-waiting ran 2-10x slower (docs/bench/sim.md); `omp` is much faster on a
machine of its own (docs/bench/worlds.md).

`workqueue` cannot take parallel calls from several Python threads at once (numba aborts
the process), which is what a `ThreadPoolExecutor` or a Dask worker with several threads
does. Every call of a ``parallel=True`` kernel therefore runs under `parallel_guard()`:
one lock per process while the layer may be `workqueue`, nothing once a thread-safe layer
(`omp`, `tbb`) runs. The kernels' results do not depend on the layer or the thread count.
"""

from __future__ import annotations

import contextlib
import os
import threading
from contextlib import AbstractContextManager
from typing import Any

DEFAULT_LAYER = "workqueue"
"""The layer `set_threading()` picks when nobody chose one."""

THREADSAFE_LAYERS = ("omp", "tbb")
"""Layers that take parallel calls from several Python threads at once."""

LAYERS = ("workqueue", "omp", "tbb", "default", "safe", "threadsafe", "forksafe")
"""What `set_threading` accepts: numba's layers and its selection rules."""

_LOCK = threading.RLock()
NO_GUARD: AbstractContextManager[None] = contextlib.nullcontext()
"""What a serial kernel's call holds (nothing)."""
_guard: AbstractContextManager[Any] | None = None  # fixed once numba's thread pool is up


def active_layer() -> str | None:
    """The layer numba's thread pool runs on, or None before the first parallel call."""
    import numba

    try:
        return str(numba.threading_layer())
    except ValueError:  # no parallel region has run yet
        return None


def set_threading(layer: str | None = None) -> str:
    """Choose numba's threading layer for this process; returns the choice in force.

    ``None`` keeps a choice made already (``NUMBA_THREADING_LAYER``, an earlier call, or
    ``numba.config.THREADING_LAYER`` set by the caller) and else picks `DEFAULT_LAYER`;
    entry points call it so. A named layer (one of `LAYERS`) replaces an earlier choice.
    Once a parallel kernel has run the layer is fixed: then ``None`` or the layer already
    running returns it, another raises RuntimeError.
    """
    import numba

    if layer is not None and layer not in LAYERS:
        raise ValueError(f"threading layer must be one of {', '.join(LAYERS)}, got {layer!r}")
    running = active_layer()
    if running is not None:
        if layer is None or layer == running:
            return running
        raise RuntimeError(f"numba's threading layer is already running ({running}); call "
                           f"set_threading({layer!r}) before the first parallel kernel")
    if layer is None:
        chosen = os.environ.get("NUMBA_THREADING_LAYER") or numba.config.THREADING_LAYER
        layer = DEFAULT_LAYER if chosen == "default" else chosen
    numba.config.THREADING_LAYER = layer
    return layer


def parallel_guard() -> AbstractContextManager[Any]:
    """The context to hold around each call of a ``parallel=True`` kernel: a process-wide
    lock unless the layer running is thread-safe (see module docstring)."""
    global _guard
    if _guard is not None:
        return _guard
    running = active_layer()
    if running is None:
        return _LOCK
    _guard = NO_GUARD if running in THREADSAFE_LAYERS else _LOCK
    return _guard
