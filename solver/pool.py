"""Worker processes: a thin wrapper around :class:`concurrent.futures.ProcessPoolExecutor`.

Every pool of the toolkit (A* per drone, trajectory solves, Monte Carlo runs, study and sweep
variants) is made here, so that all of them behave the same way when things go wrong:

* the workers ignore SIGINT and take the default action on SIGTERM: a Ctrl-C at the terminal
  reaches the whole process group, and only the main process should answer it (with the
  worker tracebacks it would otherwise print, the one-line message would be lost);
* when the code using the pool fails or is interrupted, the pending work is cancelled and the
  workers are terminated at once instead of finishing what they hold;
* a worker that dies (killed by the system, most often for lack of memory) becomes a
  :class:`~solver.errors.RunFailure` that names the setting to lower, not a traceback.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from .errors import RunFailure


def _init(initializer: Callable[..., Any] | None, initargs: tuple) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if initializer is not None:
        initializer(*initargs)


def start_pool(
    workers: int,
    context: str | None = None,
    initializer: Callable[..., Any] | None = None,
    initargs: tuple = (),
) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes (``context``: ``fork``, ``spawn`` or None for
    the platform's default) whose workers leave SIGINT to the main process."""
    ctx = mp.get_context(context) if context else None
    return ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_init, initargs=(initializer, initargs)
    )


def stop_pool(pool: ProcessPoolExecutor, failed: bool) -> None:
    """Shut ``pool`` down: wait for it after success; after a failure or an interruption,
    cancel what is queued and terminate the workers."""
    if not failed:
        pool.shutdown(wait=True)
        return
    processes = list(getattr(pool, "_processes", {}).values())  # no public handle before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(timeout=5)


def worker_died(setting: str) -> RunFailure:
    """The error for a pool whose worker died: ``setting`` is the one to lower."""
    return RunFailure(
        "a worker process died (killed by the system, most often for lack of memory): "
        f"rerun with fewer workers ({setting}=1 runs everything in the main process)"
    )


@contextmanager
def process_pool(
    workers: int,
    setting: str,
    context: str | None = None,
    initializer: Callable[..., Any] | None = None,
    initargs: tuple = (),
) -> Iterator[ProcessPoolExecutor]:
    """``with process_pool(n, "paths.workers") as pool: ...``: see the module docstring.

    Raises
    ------
    RunFailure
        When a worker died (``BrokenProcessPool``), naming ``setting``.
    """
    pool = start_pool(workers, context, initializer, initargs)
    try:
        yield pool
    except BrokenProcessPool:
        stop_pool(pool, failed=True)
        raise worker_died(setting) from None
    except BaseException:
        stop_pool(pool, failed=True)
        raise
    stop_pool(pool, failed=False)


def may_have_children() -> bool:
    """Whether this process may start workers: not a daemonic process (a Dask nanny's worker,
    a worker of a ``multiprocessing`` pool), which may have no children."""
    return not mp.current_process().daemon


def forking() -> bool:
    """Whether a pool of forked workers can be started here: ``fork`` available, and
    :func:`may_have_children`."""
    return "fork" in mp.get_all_start_methods() and may_have_children()


_FORKED: Callable[[Any], Any] | None = None
"""The function of a :func:`forked_map` pool (set just before its workers fork)."""


def _call_forked(item: Any) -> Any:
    assert _FORKED is not None
    return _FORKED(item)


def forked_map(
    fn: Callable[[Any], Any], items, workers: int, setting: str, chunksize: int = 1
) -> Iterator[Any]:
    """``fn`` of each of ``items``, in order: in a pool of ``workers`` forked processes, which
    inherit ``fn`` and all it refers to (copy on write) instead of receiving it pickled, where
    that can pay and may be done (``workers`` above 1, two items or more, :func:`forking`);
    else here, one after another. ``setting`` is the one a dead worker's error names
    (:func:`process_pool`)."""
    items = list(items)
    if workers <= 1 or len(items) < 2 or not forking():
        yield from map(fn, items)
        return
    global _FORKED
    _FORKED = fn
    try:
        with process_pool(workers, setting, "fork") as pool:
            yield from pool.map(_call_forked, items, chunksize=chunksize)
    finally:
        _FORKED = None
