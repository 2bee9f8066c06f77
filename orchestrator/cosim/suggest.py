"""The one "did you mean" of the project: the closest valid name for a misspelt key, factor,
case or variable (difflib), and the error for an unknown key of a TOML table."""
from __future__ import annotations

import difflib

__all__ = ["did_you_mean", "unknown_key"]


def did_you_mean(word: str, valid, list_all: bool = False) -> str:
    """'; did you mean X?' for the closest of ``valid``, else '; valid keys: ...' when
    ``list_all``, else ''."""
    close = difflib.get_close_matches(word, sorted(valid), n=1)
    if close:
        return f"; did you mean {close[0]!r}?"
    return f"; valid keys: {', '.join(sorted(valid))}" if list_all else ""


def unknown_key(key: str, valid, where: str) -> ValueError:
    """The error for a key that is not in ``valid`` (a TOML table ``where``)."""
    return ValueError(f"unknown key {key!r} in {where}{did_you_mean(key, valid, list_all=True)}")
