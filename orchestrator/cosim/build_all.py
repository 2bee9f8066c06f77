"""Build every FMU of the project into one folder."""
from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path

from fmu_common.code_identity import fmu_config, source_hash
from orchestrator.cosim.default_fmus import PROJECT_FMUS, default_fmu_dir, is_project_fmu

#: load points of the project's track.fmu (`railtrack build --loads N` builds others)
DEFAULT_LOADS = 4


def build_all(out: Path, n_loads: int = DEFAULT_LOADS, fmi_versions: Iterable[int] = (2,)) -> list[Path]:
    """Build track.fmu (with ``n_loads`` load points), the vehicle FMUs and contact.fmu (with
    ``n_loads`` contacts) into ``out``, for each of ``fmi_versions`` (2: those names; 3: the
    FMI 3.0 versions, ``track_fmi3.fmu``, ...)."""
    # deferred: the builders load pythonfmu's (~50 ms); a run whose FMUs are current needs none
    from fmu_common.build import fmu_file_name
    from fmu_contact import build as contact_build
    from fmu_track.build import build_track_fmu
    from fmu_vehicle import build as vehicle_build

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    versions = list(dict.fromkeys(fmi_versions))
    bad = [v for v in versions if v not in (2, 3)]
    if bad or not versions:
        raise ValueError(f"fmi_versions = {list(fmi_versions)!r}: each must be 2 or 3")
    paths = []
    for v in versions:
        paths.append(build_track_fmu(out / fmu_file_name("track.fmu", v), n_loads=n_loads, fmi_version=v))
        paths += vehicle_build.build_vehicle_fmus(out, fmi_version=v)
        paths.append(contact_build.build_contact_fmu(out / fmu_file_name(contact_build.CONTACT_FMU, v),
                                                     n_contacts=n_loads, fmi_version=v))
    return paths


def _expected_hash(package: str) -> str:
    """Source hash an FMU bundling ``package`` (and fmu_common) built from this checkout has:
    the files beside this orchestrator package (not the imported modules: in a process that
    has loaded an FMU, those may be the FMU's bundled copies)."""
    root = Path(__file__).resolve().parents[2]
    return source_hash([root / "fmu_common", root / package])


def stale_fmus(out: Path) -> list[Path]:
    """FMUs in ``out`` that are missing or were built from other sources than the installed ones."""
    out = Path(out)
    expected = {out / "track.fmu": "fmu_track", out / "vehicle_aln668.fmu": "fmu_vehicle",
                out / "vehicle_sprung.fmu": "fmu_vehicle", out / "contact.fmu": "fmu_contact"}
    hashes = {pkg: _expected_hash(pkg) for pkg in set(expected.values())}
    return [p for p, pkg in expected.items() if not p.exists() or fmu_config(p).get("source_hash") != hashes[pkg]]


def staleness(fmu: Path) -> str | None:
    """A warning when ``fmu`` (any path) was built by this project from other sources than this
    checkout's; None when it is current or was not built by this project (a foreign FMU)."""
    built = fmu_config(Path(fmu)).get("source_hash")
    if not built:
        return None
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
    pkgs = [p for p in ("fmu_track", "fmu_vehicle", "fmu_contact") if f"resources/{p}/__init__.py" in names]
    if len(pkgs) != 1:
        return None
    expected = _expected_hash(pkgs[0])
    if built == expected:
        return None
    return (f"{fmu} was built from other sources than this checkout's {pkgs[0]} (source hash {built[:12]}, "
            f"checkout {expected[:12]}): its results follow its own code; `railtrack build` rebuilds it")


def ensure_default_fmus(paths: Iterable[str | Path], say: Callable[[str], None] = print) -> Path | None:
    """Build the project's FMUs into :func:`default_fmu_dir` when one of ``paths`` is there and
    that folder's FMUs are missing or stale; returns the folder when ``paths`` use it, else None.

    ======  =====================================================================
    paths   the FMUs a run, study or sweep is about to load
    say     where the one line "building ... into DIR" goes before a build
    ======  =====================================================================

    The FMUs are built in a temporary folder beside the default one and moved in one by one
    (``os.replace``), so a process loading them at the same time sees whole files only.
    """
    if not any(is_project_fmu(p) for p in paths):
        return None
    folder = default_fmu_dir()
    if stale_fmus(folder):
        say(f"building the project's FMUs into {folder} (missing or older than the installed sources) ...")
        folder.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".building-", dir=folder))
        try:
            for built in build_all(tmp):
                os.replace(built, folder / built.name)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return folder


def train_track_fmu(track_fmu: str | Path, n_wheels: int, say: Callable[[str], None] = print) -> str:
    """The track FMU a train of ``n_wheels`` wheels runs on: ``track_fmu`` itself, unless it is the
    project's track.fmu (:data:`DEFAULT_LOADS` load points) and the train has more wheels; then
    ``track_<n>loads.fmu`` beside it, built there when missing or built from other sources.

    ==========  =================================================================
    track_fmu   the scenario's track FMU
    n_wheels    the train's wheels [-]
    say         where the one line "building ..." goes before a build
    ==========  =================================================================
    """
    if n_wheels <= DEFAULT_LOADS or not is_project_fmu(track_fmu) or Path(track_fmu).name != PROJECT_FMUS["track"]:
        return str(track_fmu)
    folder = default_fmu_dir()
    path = folder / f"track_{n_wheels}loads.fmu"
    if not path.exists() or fmu_config(path).get("source_hash") != _expected_hash("fmu_track"):
        # deferred: the builder loads pythonfmu's (~50 ms); only when this FMU is missing or stale
        from fmu_track.build import build_track_fmu

        say(f"building {path.name} ({n_wheels} load points, one per wheel of the train) into {folder} ...")
        folder.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".building-", dir=folder))
        try:
            os.replace(build_track_fmu(tmp / path.name, n_loads=n_wheels), path)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return str(path)


def fmi3_versions(paths: Iterable[str | Path], say: Callable[[str], None] = print) -> dict[str, str]:
    """The FMI 3.0 version of each of ``paths`` that is one of the project's FMUs in the default
    folder (``track.fmu`` -> ``track_fmi3.fmu`` there), built first when missing or built from
    other sources; other paths map to themselves (an FMU of one's own stays as it is)."""
    # deferred: the builders' helper (pythonfmu), for FMI 3.0 exports only
    from fmu_common.build import fmu_file_name

    paths = [str(p) for p in paths]
    out = {p: p for p in paths}
    ours = [p for p in paths if is_project_fmu(p)]
    if not ours:
        return out
    ensure_default_fmus(ours, say)
    folder = default_fmu_dir()
    targets = {p: folder / fmu_file_name(Path(p).name, 3) for p in ours}
    package = {"track": "fmu_track", "vehicle_aln668": "fmu_vehicle", "vehicle_sprung": "fmu_vehicle",
               "contact": "fmu_contact"}
    stale = [t for t in targets.values() if not t.exists() or fmu_config(t).get("source_hash") != _expected_hash(
        package[t.name.removesuffix("_fmi3.fmu")])]
    if stale:
        say(f"building the project's FMI 3.0 FMUs into {folder} ...")
        tmp = Path(tempfile.mkdtemp(prefix=".building-", dir=folder))
        try:
            for built in build_all(tmp, fmi_versions=(3,)):
                os.replace(built, folder / built.name)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    out.update({p: str(t) for p, t in targets.items()})
    return out
