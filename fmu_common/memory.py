"""Memory checks before large allocations: refuse with the number instead of failing later."""
from __future__ import annotations


def available_memory() -> int | None:
    """Memory available to this process [B] (Linux: MemAvailable of /proc/meminfo), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def format_bytes(n_bytes: float) -> str:
    """'12.3 MiB' (binary units)."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n_bytes < 1024:
            return f"{n_bytes:.1f} {unit}"
        n_bytes /= 1024
    return f"{n_bytes:.1f} TiB"
