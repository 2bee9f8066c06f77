"""Interrupts as requests: SIGINT and SIGTERM set a flag that the step loop reads between
communication steps, so no exception is ever raised inside an FMU call (pythonfmu would turn
it into fmi2Fatal). A second SIGINT while a stop is pending raises KeyboardInterrupt as usual.

``with stop_on_signals(): ...`` installs the handlers for the duration (main thread only; in
other threads, e.g. a Dask worker's, it does nothing; nested in another such block it keeps
the outer request, so a loop over runs sees a signal that came between two runs);
:data:`STOP` holds the request. :func:`sigterm_as_interrupt` is for client loops that run no
FMU code themselves (a Dask client): SIGTERM there raises KeyboardInterrupt, as Ctrl-C does.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

#: exit codes of a process stopped by a signal (128 + its number), as shells report them
EXIT_CODES = {"SIGINT": 130, "SIGTERM": 143}


class StopRequest:
    """The pending stop: ``signal`` ('SIGINT' | 'SIGTERM') or None."""

    def __init__(self) -> None:
        self.signal: str | None = None

    def __bool__(self) -> bool:
        return self.signal is not None

    def clear(self) -> None:
        self.signal = None

    def reason(self, t: float) -> str:
        what = "interrupted by the user (Ctrl-C, SIGINT)" if self.signal == "SIGINT" else f"stopped by {self.signal}"
        return f"{what} at t = {t:.6g} s; the results up to there are written"

    @property
    def exit_code(self) -> int:
        return EXIT_CODES.get(self.signal or "", 1)


STOP = StopRequest()


def _handler(signum, frame) -> None:
    name = signal.Signals(signum).name
    if STOP.signal == "SIGINT" and name == "SIGINT":
        raise KeyboardInterrupt  # asked twice: stop now
    STOP.signal = name


@contextmanager
def stop_on_signals():
    """Route SIGINT/SIGTERM to :data:`STOP` while the block runs (clears a previous request)."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGTERM) is _handler:
        yield STOP  # another thread's, or nested in an outer block that keeps the request
        return
    STOP.clear()
    old = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield STOP
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextmanager
def sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt in the main thread while the block runs (and sets
    :data:`STOP`), so a client loop stops, writes what it has and exits 143."""
    if threading.current_thread() is not threading.main_thread():
        yield STOP
        return

    def raise_interrupt(signum, frame):
        STOP.signal = "SIGTERM"
        raise KeyboardInterrupt

    STOP.clear()
    old = signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        yield STOP
    finally:
        signal.signal(signal.SIGTERM, old)
