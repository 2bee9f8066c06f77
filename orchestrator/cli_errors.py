"""The command line's one line for an OSError, and its exit code.

1 when the environment failed (disk full, quota, I/O error, read-only file system, out of
memory or file handles): the same command can work elsewhere or later; 2 otherwise (a path
that is wrong: missing, a folder where a file is wanted, no permission, ...). A write error
without a file name (numpy and json write through open files) during a command with an
output folder is reported against that folder, as is one inside the folder's hidden
staging sibling (``.<name>.*``).
"""
from __future__ import annotations

import errno
from pathlib import Path

__all__ = ["ENVIRONMENT_ERRNOS", "os_error_line"]

#: errno values that say the machine, not the input, is the problem
ENVIRONMENT_ERRNOS = frozenset(getattr(errno, n) for n in (
    "ENOSPC", "EDQUOT", "EIO", "EROFS", "EFBIG", "ENOMEM", "ENFILE", "EMFILE", "ENOBUFS", "ESTALE")
    if hasattr(errno, n))


def _inside(path: Path, out: Path) -> bool:
    """``path`` is ``out``, inside it, or inside its hidden siblings ``.<name>.*`` (staging)."""
    try:
        path, out = path.absolute(), out.absolute()
    except OSError:
        return False
    if path == out or out in path.parents:
        return True
    return any(p.parent == out.parent and p.name.startswith(f".{out.name}.") for p in (path, *path.parents))


def os_error_line(exc: OSError, out: str | Path | None = None) -> tuple[str, int]:
    """(one line, exit code) for ``exc``; ``out``: the command's output folder, if it has one."""
    code = 1 if exc.errno in ENVIRONMENT_ERRNOS else 2
    if exc.errno is None or not exc.strerror:   # raised with a message of its own
        return " ".join(str(exc).split()) or type(exc).__name__, code
    reason = exc.strerror
    filename = exc.filename
    if out is not None and (
            (filename is None and code == 1) or (filename is not None and _inside(Path(str(filename)), Path(out)))):
        return f"cannot write the results into {out}: {reason}", code
    if filename is not None:
        target = f" -> {exc.filename2}" if exc.filename2 is not None else ""
        return f"{filename}{target}: {reason}", code
    return reason, code
