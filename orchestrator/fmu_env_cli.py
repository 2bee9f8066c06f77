"""`railtrack fmu-env`: the Python an FMU starts in a host that is not Python.

Prints this interpreter's settings (the lines the build records in each FMU's
``resources/railtrack_python.txt``) and, with FMU paths, the settings each FMU recorded,
with the variable that moves FMUs to another machine or Python.
"""
from __future__ import annotations

import sys
import zipfile
from pathlib import Path

from fmu_common.python_env import settings_text
from fmu_common.slave import PYTHON_FILE


def _fmu_env(args) -> int:
    print("# this Python (what a build here records):")
    sys.stdout.write(settings_text())
    for fmu in args.fmus:
        with zipfile.ZipFile(fmu) as z:
            try:
                text = z.read(f"resources/{PYTHON_FILE}").decode("utf-8")
            except KeyError:
                raise ValueError(f"{fmu}: no resources/{PYTHON_FILE} (built before the FMUs recorded their Python)")
        print(f"# recorded in {fmu}:")
        sys.stdout.write(text)
    print("# In a host that is not Python the FMU uses, in order: RAILTRACK_PYTHON (a python3 of the same")
    print("# version, with a shared libpython, numpy and scipy), the recorded Python, python3 on PATH. To use")
    print("# this Python on this machine (e.g. FMUs built elsewhere):")
    print(f"export RAILTRACK_PYTHON={sys.executable}")
    return 0


def register_cli(sub) -> None:
    p = sub.add_parser("fmu-env", help="the Python the FMUs start in hosts that are not Python (and how to change it)")
    p.add_argument("fmus", nargs="*", help="FMU files whose recorded Python to show")
    p.set_defaults(func=_fmu_env)
