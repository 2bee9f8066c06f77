"""Build build/track.fmu from fmu_track (physics) and fmu_common (FMI glue)."""
from __future__ import annotations

from pathlib import Path

import fmu_common
import fmu_track
from fmu_common.build import build_fmu, package_dir
from fmu_common.variables import no_feedthrough
from fmu_track.interface import DEFAULT_LOADS, variable_specs

SCRIPT = package_dir(fmu_track) / "railtrack_track.py"


def build_track_fmu(dest: Path, n_loads: int = DEFAULT_LOADS, fmi_version: int = 2) -> Path:
    """Write the track FMU with ``n_loads`` load points to ``dest`` (an .fmu path), FMI
    ``fmi_version`` (2 or 3) co-simulation."""
    if int(n_loads) != n_loads or n_loads < 1:
        raise ValueError(f"n_loads = {n_loads!r} must be an integer >= 1")
    config = {"n_loads": int(n_loads)}
    specs = variable_specs(config)
    return build_fmu(
        SCRIPT, Path(dest), [package_dir(fmu_common), package_dir(fmu_track)], specs, config,
        dependencies=output_dependencies(specs), fmi_version=fmi_version,
    )


def output_dependencies(specs) -> dict[str, list[str]]:
    """Direct feedthrough: the rail outputs at a load point (displacement, velocity, slope) follow its position input
    ``load[j].x`` at once (they are evaluated there); every other output changes only in doStep."""
    deps = no_feedthrough(specs)
    for name in deps:
        if name.startswith("load[") and name.endswith((".displacement", ".velocity", ".slope")):
            deps[name] = [name.rsplit(".", 1)[0] + ".x"]
    return deps
