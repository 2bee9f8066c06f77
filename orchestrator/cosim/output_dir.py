"""A results folder that is whole or absent: checked and locked before a run, written into a
hidden sibling, renamed into place when written; a complete earlier result is replaced only by
a complete new one.

::

    with ResultsFolder(Path("results/run"), overwrite=False, is_complete=run_is_complete) as folder:
        result = run(scenario)                       # checks + lock before the run
        result.write(folder.staging)
        folder.commit(complete=result.ok)            # atomic rename into results/run, or beside it

- a complete result goes into the folder (the old one, with ``overwrite``, goes whole); an
  incomplete one (interrupted, failed) too, unless the folder holds a complete result
  (``is_complete(folder)``): it then goes beside it, into ``<name>.incomplete`` (an older
  incomplete result there is replaced whole), and the complete one stays as it was;

- an existing folder that holds results (any file) is refused unless ``overwrite``; with it
  the old folder is replaced whole at commit (no stale plots beside new data);
- a lock file ``.<name>.lock`` beside the folder (created with O_EXCL, holding the pid and the
  process's start time) refuses a second concurrent writer; a lock whose process has died, or
  whose pid now belongs to another process (started at another time), is taken over;
- the parent is created and the staging folder made before the first step, so an unwritable
  ``--out`` fails at once;
- nothing half-written ever sits in the folder: a run killed while writing leaves only the
  hidden staging folder ``.<name>.partial-<pid>``, removed by the next run into that folder.
"""
from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path
from typing import Callable

#: the suffix of the folder an incomplete result goes to when the folder holds a complete one
INCOMPLETE_SUFFIX = ".incomplete"


def atomic_write(path: Path, data: bytes | str) -> Path:
    """Write ``data`` (str: UTF-8) aside, then rename it into place: the file is whole or absent."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    os.replace(tmp, path)
    return path


class OutputError(ValueError):
    """The results folder cannot be used (exists, locked, not writable): bad input, one line."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _started(pid: int) -> str:
    """The start time of process ``pid`` (clock ticks since boot, /proc; '' where unknown)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            return f.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return ""


def _holder(text: str) -> int:
    """The pid of the live process a lock's text ('pid [start]') names, else 0."""
    parts = text.split()
    try:
        pid = int(parts[0]) if parts else 0
    except ValueError:
        return 0
    if not pid or not _alive(pid):
        return 0
    if len(parts) > 1 and _started(pid) and _started(pid) != parts[1]:
        return 0  # the pid was reused by a process started later: the lock's writer is gone
    return pid


class ResultsFolder:
    """``out``: the results folder; ``overwrite``: replace an existing one whole;
    ``is_complete(folder)``: whether a folder holds a complete result (default: any folder
    with files does)."""

    def __init__(self, out: Path, overwrite: bool = False, is_complete: Callable[[Path], bool] | None = None):
        self.out = Path(out)
        self.overwrite = bool(overwrite)
        self.lock = self.out.parent / f".{self.out.name}.lock"
        self.staging = self.out.parent / f".{self.out.name}.partial-{os.getpid()}"
        self.incomplete = self.out.parent / f"{self.out.name}{INCOMPLETE_SUFFIX}"
        self._is_complete = is_complete
        self._locked = False
        self.committed = False
        self.protected = False   # the folder holds a complete result (known once entered)

    # ------------------------------------------------------------------ before the run
    def __enter__(self) -> "ResultsFolder":
        out = self.out
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out {out} is a file, not a folder")
        if out.is_dir() and any(out.iterdir()) and not self.overwrite:
            raise OutputError(f"--out {out} already holds results; pass --overwrite to replace it whole, "
                              f"or choose another folder")
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"--out {out}: cannot create its parent folder ({exc.strerror or exc})") from None
        if self.incomplete.exists() and not self.incomplete.is_dir():
            raise OutputError(f"--out {out}: {self.incomplete} (where an incomplete result would go) is a file")
        self._take_lock()
        self.protected = out.is_dir() and any(out.iterdir()) and (
            self._is_complete is None or bool(self._is_complete(out)))
        try:
            self._remove_dead_staging()
            self.staging.mkdir()
            probe = self.staging / ".write-test"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            self._release()
            raise OutputError(f"--out {out} is not writable ({exc.strerror or exc})") from None
        return self

    def _take_lock(self) -> None:
        for _ in range(2):
            try:
                fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = _holder(self.lock.read_text())
                except OSError:
                    pid = 0
                if pid:
                    raise OutputError(f"--out {self.out} is being written by another run (process {pid}; lock "
                                      f"{self.lock}: if process {pid} is not a railtrack command, delete the "
                                      f"lock)") from None
                self.lock.unlink(missing_ok=True)  # a dead run's lock
                continue
            except OSError as exc:
                raise OutputError(f"--out {self.out} is not writable ({exc.strerror or exc})") from None
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()} {_started(os.getpid())}".strip())
            self._locked = True
            return
        raise OutputError(f"--out {self.out}: could not take the lock {self.lock}")

    def _remove_dead_staging(self) -> None:
        for p in self.out.parent.glob(f".{self.out.name}.partial-*"):
            try:
                pid = int(p.name.rsplit("-", 1)[1])
            except ValueError:
                continue
            if pid == os.getpid() or not _alive(pid):
                shutil.rmtree(p, ignore_errors=True)

    # ------------------------------------------------------------------ after the run
    def destination(self, complete: bool) -> Path:
        """Where :meth:`commit` puts a result: the folder, unless the result is incomplete and
        the folder holds a complete one (then ``<name>.incomplete`` beside it)."""
        return self.out if complete or not self.protected else self.incomplete

    def commit(self, complete: bool = True, keep=None) -> Path:
        """Move the staging folder to :meth:`destination` (atomic rename) and return it; the old
        folder there goes whole, except (into the folder itself) the entries whose name
        ``keep(name)`` accepts and the new folder lacks: they are moved into the new folder (one
        rename each, after the swap; were the process killed between, they stay in the hidden
        ``.<name>.old-<pid>`` beside it, which nothing removes)."""
        dest = self.destination(complete)
        old = None
        if dest.exists():
            old = self.out.parent / f".{dest.name}.old-{os.getpid()}"
            os.replace(dest, old)
        try:
            os.replace(self.staging, dest)
        except OSError:
            if old is not None:
                os.replace(old, dest)
            raise
        if old is not None:
            kept = [e for e in old.iterdir() if keep is not None and dest == self.out and keep(e.name)
                    and not (dest / e.name).exists()]
            for entry in kept:
                os.replace(entry, dest / entry.name)
            shutil.rmtree(old, ignore_errors=True)
        self.committed = True
        return dest

    def _release(self) -> None:
        if self._locked:
            try:
                self.lock.unlink()
            except OSError as exc:
                if exc.errno != errno.ENOENT:
                    raise
            self._locked = False

    def __exit__(self, *exc) -> None:
        if not self.committed:
            shutil.rmtree(self.staging, ignore_errors=True)
        self._release()
