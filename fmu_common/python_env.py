"""The Python an FMU's binary starts in a non-Python host, as ``key=value`` lines.

Standalone (standard library only): the build writes its output for the building
interpreter into ``resources/railtrack_python.txt``, and the FMU's binary runs this file
with another interpreter (``RAILTRACK_PYTHON``, or ``python3`` on PATH) to find it there.
Keys: ``version`` (major.minor), ``executable``, ``home`` (PYTHONHOME form: prefix, or
prefix:exec_prefix), ``libpython`` (the shared library, "" if the interpreter has none) and
one ``site`` line per directory to add with ``site.addsitedir`` (virtual environments,
numpy and scipy).

Run as ``python3 python_env.py``: prints the lines.
"""
from __future__ import annotations

import os
import site
import sys
import sysconfig


def libpython() -> str:
    """Absolute path of this interpreter's shared libpython ("" if there is none)."""
    get = sysconfig.get_config_var
    names = [n for n in (get("INSTSONAME"), get("LDLIBRARY")) if n and ".so" in n]
    names.append(f"libpython{sys.version_info[0]}.{sys.version_info[1]}{getattr(sys, 'abiflags', '')}.so.1.0")
    dirs = [d for d in (get("LIBDIR"), get("LIBPL"), os.path.join(sys.base_prefix, "lib")) if d]
    multiarch = get("MULTIARCH")
    if multiarch:
        dirs.append(os.path.join("/usr/lib", multiarch))
    for d in dirs:
        for n in names:
            path = os.path.join(d, n)
            if os.path.isfile(path):
                return os.path.realpath(path)
    return ""


def site_dirs() -> list[str]:
    """site-packages of this interpreter (its virtual environment first) and where numpy/scipy live."""
    dirs = list(site.getsitepackages())
    for name in ("numpy", "scipy"):
        try:
            spec = __import__("importlib.util").util.find_spec(name)
        except (ImportError, ValueError):
            spec = None
        if spec is not None and spec.origin:
            dirs.append(os.path.dirname(os.path.dirname(spec.origin)))
    out: list[str] = []
    for d in dirs:
        d = os.path.realpath(d)
        if os.path.isdir(d) and d not in out:
            out.append(d)
    return out


def settings() -> dict[str, object]:
    """This interpreter's settings (see the module docstring)."""
    home = sys.base_prefix if sys.base_exec_prefix == sys.base_prefix else f"{sys.base_prefix}:{sys.base_exec_prefix}"
    return {
        "version": f"{sys.version_info[0]}.{sys.version_info[1]}",
        "executable": os.path.realpath(sys.executable) if sys.executable else "",
        "home": home,
        "libpython": libpython(),
        "site": site_dirs(),
    }


def settings_text() -> str:
    """The ``key=value`` lines of :func:`settings`."""
    lines = []
    for key, value in settings().items():
        for v in value if isinstance(value, list) else [value]:
            lines.append(f"{key}={v}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(settings_text())
