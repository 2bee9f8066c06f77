"""Third-party FMI hosts for the tests: fmusim (FMI 2.0 and 3.0 builds) found or built, and run
from a plain environment (``env -i PATH=/usr/bin:/bin HOME=...``: no LD_PRELOAD, PYTHONHOME or
PYTHONPATH). Not a test module.

fmusim comes from ``RAILTRACK_FMUSIM`` (``RAILTRACK_FMUSIM3`` for the FMI 3.0 build), ``fmusim``
on PATH (FMI 2.0 only), or is built by tests/hosts/fmusim/build.sh into build/fmusim
(build/fmusim3); .ci/run builds both first. Without one the tests that need it skip, unless
``RAILTRACK_REQUIRE_HOSTS=1`` (set by .ci/run) makes that a failure.
"""
from __future__ import annotations

import csv
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
HOSTS = Path(__file__).resolve().parent / "hosts"
PLAIN = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/")}


def unavailable(reason: str):
    if os.environ.get("RAILTRACK_REQUIRE_HOSTS") == "1":
        pytest.fail(reason)
    pytest.skip(reason)


def find_fmusim(fmi_version: int = 2) -> Path:
    """The fmusim executable for FMI ``fmi_version`` (2 or 3), built when missing."""
    env, folder = ("RAILTRACK_FMUSIM", "fmusim") if fmi_version == 2 else ("RAILTRACK_FMUSIM3", "fmusim3")
    on_path = shutil.which("fmusim") if fmi_version == 2 else None
    for cand in (os.environ.get(env), on_path, str(ROOT / "build" / folder / "build" / "fmusim" / "fmusim")):
        if cand and os.access(cand, os.X_OK):
            return Path(cand)
    if shutil.which("cmake") is None and os.environ.get("RAILTRACK_REQUIRE_HOSTS") != "1":
        unavailable(f"fmusim (FMI {fmi_version}) not found (set {env} or run "
                    f"tests/hosts/fmusim/build.sh build/{folder} {fmi_version})")
    res = subprocess.run([str(HOSTS / "fmusim" / "build.sh"), str(ROOT / "build" / folder), str(fmi_version)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        unavailable(f"building fmusim (FMI {fmi_version}) failed: {res.stdout[-2000:]}{res.stderr[-2000:]}")
    return Path(res.stdout.strip().splitlines()[-1])


def run_fmusim(fmusim, fmu, *, stop=2e-4, step=1e-4, start_values=None, extra=(), env=None, out=None):
    """Run fmusim on ``fmu``; returns (process, {column: array})."""
    out = out or Path(fmu).with_suffix(".csv")
    cmd = [str(fmusim), "--interface-type", "cs", "--stop-time", repr(stop), "--output-interval", repr(step),
           "--output-file", str(out), *extra]
    for k, v in (start_values or {}).items():
        cmd += ["--start-value", k, str(v)]
    cmd.append(str(fmu))
    proc = subprocess.run(cmd, env=dict(PLAIN, **(env or {})), capture_output=True, text=True, timeout=120)
    data = {}
    if proc.returncode == 0 and out.exists():
        with open(out, newline="") as f:
            rows = list(csv.reader(f))
        cols = list(zip(*[[float(x) for x in r] for r in rows[1:]], strict=True))
        data = {name: np.array(col) for name, col in zip(rows[0], cols, strict=True)}
    return proc, data


def check_ok(proc):
    assert proc.returncode == 0, f"exit code {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert "[Fatal]" not in proc.stdout + proc.stderr and "[Error]" not in proc.stdout + proc.stderr, proc.stdout + proc.stderr
