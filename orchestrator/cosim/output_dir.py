"""A results folder that is whole or absent: checked and locked before a run, written into a
hidden sibling, renamed into place when complete.

::

    with ResultsFolder(Path("results/run"), overwrite=False) as folder:  # checks + lock, before the run
        result = run(scenario)
        result.write(folder.staging)
        folder.commit()                  # atomic rename; the old folder (with --overwrite) goes whole

- an existing folder that holds results (any file) is refused unless ``overwrite``; with it
  the old folder is replaced whole at commit (no stale plots beside new data);
- a lock file ``.<name>.lock`` beside the folder (created with O_EXCL, holding the pid)
  refuses a second concurrent writer; a lock whose process has died is taken over;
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


class ResultsFolder:
    """``out``: the results folder; ``overwrite``: replace an existing one whole."""

    def __init__(self, out: Path, overwrite: bool = False):
        self.out = Path(out)
        self.overwrite = bool(overwrite)
        self.lock = self.out.parent / f".{self.out.name}.lock"
        self.staging = self.out.parent / f".{self.out.name}.partial-{os.getpid()}"
        self._locked = False
        self.committed = False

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
        self._take_lock()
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
                    pid = int(self.lock.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and _alive(pid):
                    raise OutputError(f"--out {self.out} is being written by another run (process {pid}; "
                                      f"lock {self.lock})") from None
                self.lock.unlink(missing_ok=True)  # a dead run's lock
                continue
            except OSError as exc:
                raise OutputError(f"--out {self.out} is not writable ({exc.strerror or exc})") from None
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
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
    def commit(self, keep=None) -> Path:
        """Move the staging folder into place (atomic rename); the old folder goes whole, except
        the entries whose name ``keep(name)`` accepts and the new folder lacks: they are moved
        into the new folder (one rename each, after the swap; were the process killed between,
        they stay in the hidden ``.<name>.old-<pid>`` beside it, which nothing removes)."""
        old = None
        if self.out.exists():
            old = self.out.parent / f".{self.out.name}.old-{os.getpid()}"
            os.replace(self.out, old)
        try:
            os.replace(self.staging, self.out)
        except OSError:
            if old is not None:
                os.replace(old, self.out)
            raise
        if old is not None:
            kept = [e for e in old.iterdir() if keep is not None and keep(e.name) and not (self.out / e.name).exists()]
            for entry in kept:
                os.replace(entry, self.out / entry.name)
            shutil.rmtree(old, ignore_errors=True)
        self.committed = True
        return self.out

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
