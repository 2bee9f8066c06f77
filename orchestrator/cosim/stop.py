"""Signals as requests: SIGINT, SIGTERM and SIGHUP set a flag that the commands read at their
safe points (between communication steps, between runs, between phases), so no exception is
ever raised by a signal: not inside an FMU call (pythonfmu would turn it into fmi2Fatal), not
in an import (a half-imported matplotlib), not in a Dask callback (where it would be swallowed).

``with stop_on_signals(): ...`` installs the handlers for the duration (main thread only; in
other threads, e.g. a Dask worker's, it does nothing; nested in another such block it keeps
the outer request, so a loop over runs sees a signal that came between two runs). The command
line installs them first thing, for the whole command. :data:`STOP` holds the request: the
first signal's name; later signals change nothing (the stop is already under way; SIGKILL
stops a process at once). :func:`request_stop` sets it from code (a Dask worker asked by its
client to stop its run).

:func:`pause_here` is the test hook: ``RAILTRACK_PAUSE_AT=point[,point...]`` makes the command
process (the one that called :func:`stop_on_signals` in its main thread) write
``RAILTRACK_PAUSE_FILE`` when it reaches a named point (:data:`PAUSE_POINTS`) and wait there
until a signal arrives (or the test deletes the file), so a test acts in a known phase without
timing anything.
"""
from __future__ import annotations

import os
import signal
import threading
import time
from contextlib import contextmanager

#: the signals handled, with the exit code of a process they stopped (128 + number, as shells report)
EXIT_CODES = {"SIGINT": 130, "SIGTERM": 143, "SIGHUP": 129}
_SIGNALS = tuple(getattr(signal, name) for name in EXIT_CODES if hasattr(signal, name))

#: the points :func:`pause_here` knows: the command has started (handlers installed, nothing
#: imported or built yet); the work is under way (a pass's first step, a study's or sweep's
#: first run recorded); one run is left in flight (a pass's last step); a sensitivity study
#: between its Morris runs and its statistics; the work is done and the files are being written
PAUSE_POINTS = ("start", "running", "last-run", "between-phases", "writing")
PAUSE_AT_ENV, PAUSE_FILE_ENV = "RAILTRACK_PAUSE_AT", "RAILTRACK_PAUSE_FILE"
#: the longest a pause waits for its signal [s] (a test that never sends one fails, it does not hang)
PAUSE_TIMEOUT = 120.0


class StopRequest:
    """The pending stop: ``signal`` ('SIGINT' | 'SIGTERM' | 'SIGHUP') or None."""

    def __init__(self) -> None:
        self.signal: str | None = None

    def __bool__(self) -> bool:
        return self.signal is not None

    def clear(self) -> None:
        self.signal = None

    @property
    def what(self) -> str:
        """The request in words: 'interrupted by the user (Ctrl-C, SIGINT)', 'stopped by SIGTERM', ..."""
        if self.signal == "SIGINT":
            return "interrupted by the user (Ctrl-C, SIGINT)"
        if self.signal == "SIGHUP":
            return "stopped by SIGHUP (the terminal closed)"
        return f"stopped by {self.signal}"

    def reason(self, t: float) -> str:
        return f"{self.what} at t = {t:.6g} s; the results up to there are written"

    @property
    def exit_code(self) -> int:
        return EXIT_CODES.get(self.signal or "", 1)


STOP = StopRequest()
_state = {"command_pid": None, "paused": set(), "off": 0}


def _handler(signum, frame) -> None:
    if STOP.signal is None:
        STOP.signal = signal.Signals(signum).name


def request_stop(name: str = "SIGTERM") -> None:
    """Request a stop as the signal ``name`` would (first request kept)."""
    if STOP.signal is None:
        STOP.signal = name


def clear_request() -> None:
    """Withdraw the request (a worker whose runs were ended, ready for the next ones)."""
    STOP.clear()


@contextmanager
def stop_on_signals():
    """Route SIGINT/SIGTERM/SIGHUP to :data:`STOP` while the block runs (clears a previous request;
    a signal ignored when the block starts stays ignored)."""
    if threading.current_thread() is not threading.main_thread() or _handler in map(signal.getsignal, _SIGNALS):
        yield STOP  # another thread's, or nested in an outer block that keeps the request
        return
    STOP.clear()
    # a signal the command was started with ignored stays ignored: `nohup` (SIGHUP), a background
    # job of a script (SIGINT) asked for that, as Python's own Ctrl-C handling respects
    old = {s: signal.signal(s, _handler) for s in _SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
    _state["command_pid"], _state["paused"] = os.getpid(), set()
    try:
        yield STOP
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _state["command_pid"] = None


def pause_enabled(point: str) -> bool:
    """True when :func:`pause_here` would pause at ``point`` (read once, outside hot loops)."""
    wanted = os.environ.get(PAUSE_AT_ENV)
    if not wanted or _state["command_pid"] != os.getpid() or point in _state["paused"] or _state["off"]:
        return False
    if threading.current_thread() is not threading.main_thread():
        return False
    return point in {p.strip() for p in wanted.split(",")}


@contextmanager
def pauses_off():
    """No pause inside the block: a study's runs in this process, whose command's own points count."""
    _state["off"] += 1
    try:
        yield
    finally:
        _state["off"] -= 1


class Stopped(Exception):
    """A command stopped by a signal before it computed anything: nothing was written."""

    def __init__(self, stop: StopRequest, what: str):
        super().__init__(f"{stop.what} {what}: nothing was written")
        self.exit_code = stop.exit_code


def pause_here(point: str) -> None:
    """The test hook (module docstring): at a point named in ``RAILTRACK_PAUSE_AT``, write
    ``RAILTRACK_PAUSE_FILE`` (the point's name) and wait until a signal has arrived or the file
    has been deleted (the test lets the command go on; at most :data:`PAUSE_TIMEOUT`); once per
    point and process; nothing otherwise."""
    if point not in PAUSE_POINTS:
        raise ValueError(f"unknown pause point {point!r}; known: {', '.join(PAUSE_POINTS)}")
    if not pause_enabled(point):
        return
    _state["paused"].add(point)
    path = os.environ.get(PAUSE_FILE_ENV)
    if path:
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(point)
        os.replace(tmp, path)
    deadline = time.monotonic() + PAUSE_TIMEOUT
    while not STOP and time.monotonic() < deadline and (not path or os.path.exists(path)):
        time.sleep(0.005)
