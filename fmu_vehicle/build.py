"""Build the vehicle FMUs: ``build_vehicle_fmus(out_dir, n_sprung)``.

Command line: ``python -m fmu_vehicle.build OUT_DIR [--n-sprung N]``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import fmu_common
import fmu_vehicle
from fmu_common.build import build_fmu, fmu_file_name, package_dir
from fmu_common.variables import no_feedthrough
from fmu_vehicle.railtrack_vehicle_aln668 import RailtrackVehicleAln668
from fmu_vehicle.railtrack_vehicle_sprung import RailtrackVehicleSprung, wheel_count

HERE = Path(__file__).resolve().parent
ALN668_FMU = "vehicle_aln668.fmu"
SPRUNG_FMU = "vehicle_sprung.fmu"


def build_vehicle_fmus(out_dir: Path, n_sprung: int = 2, fmi_version: int = 2) -> list[Path]:
    """Write ``out_dir/vehicle_aln668.fmu`` and ``out_dir/vehicle_sprung.fmu`` (n_sprung wheels);
    with ``fmi_version`` 3 their FMI 3.0 versions ``vehicle_aln668_fmi3.fmu``, ``vehicle_sprung_fmi3.fmu``.

    Returns the two paths. Raises ValueError if n_sprung is not an integer >= 1.
    """
    sprung_config = {"n": n_sprung}
    wheel_count(sprung_config)  # validate before building anything
    out_dir = Path(out_dir)
    packages = [package_dir(fmu_common), package_dir(fmu_vehicle)]
    aln_config: dict = {}
    aln_specs = RailtrackVehicleAln668.variable_specs(aln_config)
    aln = build_fmu(HERE / "railtrack_vehicle_aln668.py", out_dir / fmu_file_name(ALN668_FMU, fmi_version), packages,
                    aln_specs, aln_config, dependencies=no_feedthrough(aln_specs), fmi_version=fmi_version)
    sprung_specs = RailtrackVehicleSprung.variable_specs(sprung_config)
    sprung = build_fmu(HERE / "railtrack_vehicle_sprung.py", out_dir / fmu_file_name(SPRUNG_FMU, fmi_version),
                       packages, sprung_specs, sprung_config, dependencies=no_feedthrough(sprung_specs),
                       fmi_version=fmi_version)
    return [aln, sprung]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--n-sprung", type=int, default=2, help="number of wheels of the sprung-mass vehicle")
    args = parser.parse_args(argv)
    for path in build_vehicle_fmus(args.out_dir, args.n_sprung):
        print(path)


if __name__ == "__main__":
    main()
