"""Build build/contact.fmu: ``build_contact_fmu(dest, n_contacts=4)``.

The FMU carries its Python sources in ``resources/``: ``fmu_common`` (FMI glue) and
``fmu_contact`` (this package: the Hertz law, the irregularity and the slave), nothing of
the master.

After ``fmu_common.build.build_fmu`` (pythonfmu + units + error proxy) one more step writes
the direct feedthrough into ``ModelStructure/Outputs`` (``dependencies`` and
``dependenciesKind``), which pythonfmu leaves out (meaning "depends on every input").

Command line: ``python -m fmu_contact.build OUT.fmu [--contacts N] [--csv PROFILE.csv]``.
"""
from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import fmu_common
import fmu_contact
from fmu_common.build import build_fmu, package_dir
from fmu_contact.interface import DEFAULT_CONTACTS, DEFAULT_CSV, output_dependencies, variable_specs

SCRIPT = package_dir(fmu_contact) / "railtrack_contact.py"
CONTACT_FMU = "contact.fmu"


def build_contact_fmu(dest: Path, n_contacts: int = DEFAULT_CONTACTS, profile_csv: Path | None = None,
                      fmi_version: int = 2) -> Path:
    """Write the contact FMU with ``n_contacts`` contacts to ``dest`` (an .fmu path), FMI
    ``fmi_version`` (2 or 3) co-simulation.

    ``profile_csv`` (optional): a measured profile (columns x [m], z [m]) bundled as
    ``resources/irregularity.csv``, the default of ``irregularity.csv_file`` (kind = 2).
    ``resources/requirements.txt`` lists numpy and scipy for ``pythonfmu deploy``.
    Raises ValueError unless n_contacts is an integer >= 1 or if the CSV does not exist.
    """
    if isinstance(n_contacts, bool) or int(n_contacts) != n_contacts or n_contacts < 1:
        raise ValueError(f"n_contacts = {n_contacts!r} must be an integer >= 1")
    config = {"n_contacts": int(n_contacts)}
    packages = [package_dir(fmu_common), package_dir(fmu_contact)]
    gone = [str(p) for p in packages if not p.is_dir()]
    if gone:
        raise RuntimeError(
            f"cannot bundle {', '.join(gone)}: the package was imported from the resources folder of an FMU "
            "loaded in this process (since removed); build the FMUs before loading any pythonfmu FMU in-process"
        )
    dest = Path(dest)
    with tempfile.TemporaryDirectory(prefix="railtrack_contact_") as tmp:
        if profile_csv is not None:
            src = Path(profile_csv)
            if not src.is_file():
                raise ValueError(f"profile_csv = {str(src)!r} does not exist")
            staged = Path(tmp) / DEFAULT_CSV
            shutil.copyfile(src, staged)
            packages.append(staged)
        build_fmu(SCRIPT, dest, packages, variable_specs(config), config, dependencies=output_dependencies(config),
                  fmi_version=fmi_version)
    return dest


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Build the contact FMU")
    parser.add_argument("dest", type=Path, help="output .fmu path (e.g. build/contact.fmu)")
    parser.add_argument("--contacts", type=int, default=DEFAULT_CONTACTS, help="number of contacts (default 4)")
    parser.add_argument("--csv", type=Path, help="measured profile to bundle (irregularity.kind = 2)")
    args = parser.parse_args(argv)
    print(build_contact_fmu(args.dest, args.contacts, args.csv))


if __name__ == "__main__":
    main()
