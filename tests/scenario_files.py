"""Test helper: the short scenario and sweep files the command-line tests run."""
from __future__ import annotations

import json
from pathlib import Path


def scenario_file(path: Path, fmu_dir: Path, *, top: str = "", extra: str = "", vehicle: str | None = None,
                  end_time: float = 0.2, n_sleepers: int = 60) -> Path:
    """A pass on a smooth track of ``n_sleepers`` (``top``: top-level lines; ``extra``: lines
    after the [output] table, e.g. more keys of it or more tables)."""
    path.write_text(f"""end_time = {end_time}
{top}
[track]
fmu = "{fmu_dir / 'track.fmu'}"
[track.parameters]
n_sleepers = {n_sleepers}
[vehicle]
fmu = "{vehicle or fmu_dir / 'vehicle_aln668.fmu'}"
[irregularity]
kind = "none"
[output]
plots = false
{extra}
""", encoding="utf-8")
    return path


def sweep_file(path: Path, fmu_dir: Path, speeds: list[float], extra: str = "") -> Path:
    """Short cases: N = 40 sleepers, 0.05 s, extrapolated coupling, FRA class 6, one per speed."""
    path.write_text(f"""
mode = "cases"
[base]
scheme = "extrapolated"
end_time = 0.05
margin = 3.0
[base.track]
fmu = {json.dumps(str(fmu_dir / "track.fmu"))}
[base.track.parameters]
n_sleepers = 40
[base.vehicle]
fmu = {json.dumps(str(fmu_dir / "vehicle_aln668.fmu"))}
[base.irregularity]
kind = "fra"
track_class = 6
[[cases]]
speed = {json.dumps(speeds)}
{extra}""", encoding="utf-8")
    return path
