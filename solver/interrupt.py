"""Stopping a run on a signal, even when Python swallowed the exception the signal raised.

A signal handler runs between two bytecodes of the main thread, wherever it is. Where Python
calls code whose exceptions it cannot pass on (``os.fork``'s hooks, which the logging module
registers; ``__del__``; weakref callbacks), the ``KeyboardInterrupt`` raised there is printed as
"Exception ignored" and dropped, and the run would go on to the end. So the handlers also leave
the signal pending here, and the runner calls :func:`check` before it commits a stage: a stage
that was interrupted is then never written, whether or not its exception got through. Python's
own report of the swallowed exception, and of any it swallows after it while the interruption is
pending (a traceback of the fork hook on the user's terminal), is left out; a hook of the
caller's own still gets them.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from typing import Any


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it unwinds like Ctrl-C: every ``finally`` and
    ``with`` runs, the stage being written is dropped, the workers are stopped."""


_pending: type[KeyboardInterrupt] | None = None


def _on_sigterm(signum: int, frame: Any) -> None:
    global _pending
    _pending = Terminated
    raise Terminated()


def _on_sigint(signum: int, frame: Any) -> None:
    global _pending
    _pending = _pending or KeyboardInterrupt
    raise KeyboardInterrupt()


def check() -> None:
    """Raise the interruption a handler of :func:`handling` saw, if any, once more (after it was
    swallowed, or caught by code that should have let it through)."""
    if _pending is not None:
        raise _pending()


@contextmanager
def handling() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` and SIGINT ``KeyboardInterrupt``,
    and either stays pending for :func:`check`. A signal whose handler is not Python's default
    (an embedding program's own) is left alone, as is everything outside the main thread."""
    global _pending
    outer, _pending = _pending, None
    previous: dict[int, Callable | int | None] = {}
    defaults = {
        signal.SIGTERM: (signal.SIG_DFL, _on_sigterm),
        signal.SIGINT: (signal.default_int_handler, _on_sigint),
    }
    for signum, (default, handler) in defaults.items():
        if signal.getsignal(signum) is default:
            with suppress(ValueError):  # not the main thread: left alone
                previous[signum] = signal.signal(signum, handler)
    report = sys.unraisablehook

    def quiet(unraisable) -> None:
        # an interruption is pending: Python's printed report of it, or of what it left behind
        # in code that cannot pass exceptions on (logging's fork hook, its lock not taken when
        # the signal landed, then fails to release it: "RuntimeError: cannot release
        # un-acquired lock", seen in a make test), would be a stray traceback on a run that is
        # stopping anyway
        if not (_pending is not None and report is sys.__unraisablehook__):
            report(unraisable)

    sys.unraisablehook = quiet
    try:
        yield
    finally:
        sys.unraisablehook = report
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _pending = outer
