"""Values remembered per process in a bounded table (a study's worker repeats its inputs)."""
from __future__ import annotations

from typing import Any, Callable, Hashable


def remembered(table: dict, key: Hashable, make: Callable[[], Any], kept: int) -> Any:
    """``table[key]``, made by ``make()`` when missing. A full table (``kept`` entries) is
    emptied before the new entry: memory stays bounded without LRU bookkeeping. The value is
    shared by every caller: read it only."""
    value = table.get(key)
    if value is None:
        value = make()
        if len(table) >= kept:
            table.clear()
        table[key] = value
    return value
