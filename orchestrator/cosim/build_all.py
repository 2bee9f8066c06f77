"""Build every FMU of the project into one folder."""
from __future__ import annotations

from pathlib import Path

from fmu_track.build import build_track_fmu


def build_all(out: Path, n_loads: int = 4) -> list[Path]:
    """Build track.fmu (with ``n_loads`` load points), the vehicle FMUs and contact.fmu (with
    ``n_loads`` contacts) into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    from fmu_contact import build as contact_build
    from fmu_vehicle import build as vehicle_build

    paths = [build_track_fmu(out / "track.fmu", n_loads=n_loads)]
    paths += vehicle_build.build_vehicle_fmus(out)
    paths.append(contact_build.build_contact_fmu(out / contact_build.CONTACT_FMU, n_contacts=n_loads))
    return paths


def stale_fmus(out: Path) -> list[Path]:
    """FMUs in ``out`` that are missing or were built from other sources than the installed ones."""
    import fmu_common
    import fmu_contact
    import fmu_track
    import fmu_vehicle
    from fmu_common.build import fmu_config, package_dir, source_hash

    out = Path(out)
    common = package_dir(fmu_common)
    vh = source_hash([common, package_dir(fmu_vehicle)])
    expected = {
        out / "track.fmu": source_hash([common, package_dir(fmu_track)]),
        out / "vehicle_aln668.fmu": vh,
        out / "vehicle_sprung.fmu": vh,
        out / "contact.fmu": source_hash([common, package_dir(fmu_contact)]),
    }
    return [p for p, h in expected.items() if not p.exists() or fmu_config(p).get("source_hash") != h]
