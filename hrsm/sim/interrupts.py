"""SIGTERM handled like Ctrl-C, so that a terminated run saves what it had.

``kill PID`` (what a job scheduler, a sweep or ``timeout`` sends) would otherwise end the
process at once; within :func:`sigterm_as_interrupt` it raises :class:`hrsm.errors.Terminated`,
a :class:`KeyboardInterrupt`, which the simulator turns into an ``interrupted`` run.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

from hrsm.errors import Terminated

__all__ = ["interrupt_signal_name", "sigterm_as_interrupt"]


def interrupt_signal_name(interrupt: BaseException) -> str:
    """``"SIGTERM"`` for :class:`Terminated`, else ``"SIGINT"``."""
    return "SIGTERM" if isinstance(interrupt, Terminated) else "SIGINT"


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (main thread only, else no-op)."""

    def handler(signum: int, frame: object) -> None:
        raise Terminated

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: only the main thread handles signals
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
