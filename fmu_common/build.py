"""Build a pythonfmu FMU from a SafeSlave script, then finish it.

Finishing steps (after ``pythonfmu``'s own builder):
1. units from the variable table are written into the modelDescription
   (``unit`` attributes plus a ``UnitDefinitions`` section), which pythonfmu cannot do;
2. on Linux, when gcc is available, the error proxy (``error_proxy.c``) is compiled and
   becomes the FMU's binary, with pythonfmu's library renamed next to it, so that errors
   logged by the slave are returned as fmi2Error (see ``slave.py``);
   The binary also starts the FMU's Python in hosts that are not Python (``python_boot.c``)
   from ``resources/railtrack_python.txt``: the building interpreter's settings
   (``python_env.py``);
3. ``min``/``max`` from each VarSpec's accepted range and a ``DefaultExperiment`` are written
   into the modelDescription;
4. inputs that declare ``derivative_of`` (VarSpec) make the FMU interpolate its inputs:
   ``canInterpolateInputs="true"`` is written into the modelDescription and the proxy maps
   fmi2SetRealInputDerivatives (order 1) of the base input onto the derivative input (the
   value references are compiled into the proxy); pythonfmu itself has no such function.
5. with the proxy, the FMU carries binaries for the proxy's platform only: pythonfmu's
   libraries for other platforms (win64) do not implement what the proxy makes the
   modelDescription declare, and an FMU never declares what one of its binaries cannot do
   (``binaries.py`` checks it). Without the proxy, the FMU keeps pythonfmu's binaries and
   declares only what they do.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from pythonfmu.builder import FmuBuilder  # imported first: a loaded FMU may later put its own pythonfmu on sys.path
from pythonfmu3.builder import FmuBuilder as Fmu3Builder  # the same for pythonfmu3 (FMI 3.0 builds)

from .code_identity import CONFIG_FILE, package_hashes, source_hash
from .python_env import settings_text
from .slave import PYTHON_FILE
from .variables import VarSpec, derivative_pairs

HERE = Path(__file__).resolve().parent
INNER_SUFFIX = "_pythonfmu"
#: what an FMU's Python needs besides its bundled sources (`pythonfmu deploy -f X.fmu` installs it)
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"
#: DefaultExperiment of every FMU: start and stop time [s], communication step [s] (the
#: orchestrator's default Jacobi step, 1e-5 s; assumption: 0.1 s is a short, complete test run)
DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 0.1, "stepSize": 1e-5}


def declare_output_dependencies(fmu: Path, dependencies: Mapping[str, Sequence[str]], kind: str = "dependent") -> None:
    """Rewrite ``fmu``'s ModelStructure: each output named in ``dependencies`` gets
    ``dependencies`` = the 1-based indices of the listed variables and ``dependenciesKind`` =
    ``kind`` for each (an empty list declares that the output depends on no input).

    Raises ValueError for a name that is not a variable, or an output missing from the table.
    """
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = root.find("ModelVariables").findall("ScalarVariable")
    index = {sv.get("name"): i for i, sv in enumerate(variables, start=1)}
    by_index = {i: name for name, i in index.items()}
    for name, inputs in dependencies.items():
        for n in (name, *inputs):
            if n not in index:
                raise ValueError(f"{fmu.name}: no variable {n!r} (dependencies of {name!r})")
    outputs = root.find("ModelStructure/Outputs")
    for unknown in outputs.findall("Unknown"):
        name = by_index[int(unknown.get("index"))]
        if name not in dependencies:
            raise ValueError(f"{fmu.name}: no dependencies declared for the output {name!r}")
        deps = [str(index[n]) for n in dependencies[name]]
        unknown.set("dependencies", " ".join(deps))
        unknown.set("dependenciesKind", " ".join([kind] * len(deps)))
    ET.indent(root)
    xml = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    fd, tmp = tempfile.mkstemp(suffix=".fmu", dir=fmu.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                data = xml if item.filename == "modelDescription.xml" else zin.read(item.filename)
                zout.writestr(item, data)
        os.replace(tmp, fmu)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _fmpy_headers() -> Path:
    # deferred: fmpy only for its C headers, when the proxy is compiled
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def range_attributes(spec: VarSpec) -> dict[str, str]:
    """FMI ``min``/``max`` of a variable from its accepted range (``positive``: the smallest
    value > 0, 5e-324 for a Real and 1 for an Integer, since FMI bounds are inclusive)."""
    if spec.type == "Boolean":
        return {}
    out = {}
    lower = spec.lower
    if spec.positive:
        tiny = 1 if spec.type == "Integer" else math.nextafter(0.0, 1.0)
        lower = tiny if lower is None else max(lower, tiny)
    for key, bound in (("min", lower), ("max", spec.upper)):
        if bound is not None:
            out[key] = str(int(math.ceil(bound) if key == "min" else math.floor(bound))) if spec.type == "Integer" else repr(float(bound))
    return out


def _finish_model_description(xml_bytes: bytes, specs: Sequence[VarSpec], interpolate: bool = False,
                              experiment: Mapping[str, float] | None = None) -> bytes:
    """Units, min/max, canInterpolateInputs and the DefaultExperiment (see the module docstring)."""
    root = ET.fromstring(xml_bytes)
    if interpolate:
        root.find("CoSimulation").set("canInterpolateInputs", "true")
    table = {s.name: s for s in specs}
    units = {s.name: s.unit for s in specs if s.type == "Real" and s.unit}
    used = sorted(set(units.values()))
    for sv in root.iter("ScalarVariable"):
        spec = table.get(sv.get("name"))
        if spec is None:
            continue
        typed = sv.find(spec.type)
        if typed is None:
            continue
        unit = units.get(spec.name)
        if unit:
            typed.set("unit", unit)
        for key, value in range_attributes(spec).items():
            typed.set(key, value)
    children = list(root)
    pos = next(i for i, ch in enumerate(children) if ch.tag == "CoSimulation") + 1
    if used:
        ud = ET.Element("UnitDefinitions")
        for u in used:
            ET.SubElement(ud, "Unit", name=u)
        root.insert(pos, ud)
    experiment = DEFAULT_EXPERIMENT if experiment is None else experiment
    if experiment and root.find("DefaultExperiment") is None:
        # schema order: ... UnitDefinitions, TypeDefinitions, LogCategories, DefaultExperiment, VendorAnnotations, ModelVariables
        de = ET.Element("DefaultExperiment", {k: repr(float(v)) for k, v in experiment.items()})
        names = [ch.tag for ch in root]
        root.insert(names.index("ModelVariables") - (1 if "VendorAnnotations" in names else 0), de)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _derivative_map(md_xml: bytes, specs: Sequence[VarSpec]) -> list[tuple[int, int]]:
    """(value reference of an input, value reference of its derivative input) pairs."""
    vr = {sv.get("name"): int(sv.get("valueReference")) for sv in ET.fromstring(md_xml).iter("ScalarVariable")}
    return [(vr[u], vr[du]) for u, du in derivative_pairs(specs)]


def _compile_proxy(model_identifier: str, out_dir: Path, derivatives: Sequence[tuple[int, int]] = ()) -> Path | None:
    """Compile the error proxy for this platform; None if that is not possible here."""
    if not sys.platform.startswith("linux") or shutil.which("gcc") is None:
        return None
    inner = f"{model_identifier}{INNER_SUFFIX}.so"
    target = out_dir / f"{model_identifier}.so"
    deriv = []
    if derivatives:
        pairs = ",".join(f"{{{u}u,{du}u}}" for u, du in derivatives)
        deriv = [f"-DDERIV_PAIRS={pairs}", f"-DDERIV_N={len(derivatives)}"]
    include = sysconfig.get_config_var("INCLUDEPY") or sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").exists():
        warnings.warn(f"error proxy not compiled: no Python.h in {include} (install the Python development headers)", stacklevel=2)
        return None
    cmd = [
        "gcc", "-shared", "-fPIC", "-O2", "-std=gnu11",
        f"-I{_fmpy_headers()}", f"-I{include}", f'-DINNER_NAME="{inner}"', *deriv,
        str(HERE / "error_proxy.c"), str(HERE / "proxy_common.c"), str(HERE / "python_boot.c"), "-o", str(target), "-ldl",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        warnings.warn(f"error proxy not compiled (errors will surface as fmi2Discard/OK): {res.stderr.strip()}", stacklevel=2)
        return None
    return target


def _compile_proxy3(model_identifier: str, out_dir: Path) -> Path | None:
    """Compile the FMI 3.0 proxy (error_proxy3.c) for this platform; None if that is not possible here."""
    if not sys.platform.startswith("linux") or shutil.which("gcc") is None:
        return None
    # deferred: the generator of the proxy's forwarders, for FMI 3.0 builds only
    from .fmi3_forwarders import forwarders

    include = sysconfig.get_config_var("INCLUDEPY") or sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").exists():
        warnings.warn(f"FMI 3.0 proxy not compiled: no Python.h in {include} (install the Python development headers)",
                      stacklevel=2)
        return None
    (out_dir / "fmi3_forwarders.inc").write_text(
        forwarders((_fmpy_headers() / "fmi3FunctionTypes.h").read_text(encoding="utf-8")), encoding="utf-8")
    target = out_dir / f"{model_identifier}.so"
    cmd = [
        "gcc", "-shared", "-fPIC", "-O2", "-std=gnu11", f"-I{_fmpy_headers()}", f"-I{include}", f"-I{HERE}",
        f"-I{out_dir}", f'-DINNER_NAME="{model_identifier}{INNER_SUFFIX}.so"',
        str(HERE / "error_proxy3.c"), str(HERE / "proxy_common.c"), str(HERE / "python_boot.c"), "-o", str(target), "-ldl",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        warnings.warn(f"FMI 3.0 proxy not compiled (the FMU keeps pythonfmu3's binary): {res.stderr.strip()}",
                      stacklevel=2)
        return None
    return target


def build_fmu(
    script: Path,
    dest: Path,
    packages: Iterable[Path],
    specs: Sequence[VarSpec],
    config: dict | None = None,
    error_proxy: bool = True,
    dependencies: Mapping[str, Sequence[str]] | None = None,
    default_experiment: Mapping[str, float] | None = None,
    fmi_version: int = 2,
) -> Path:
    """Build ``dest`` (an .fmu path) from ``script`` with ``packages`` in its resources.

    ``fmi_version`` 3: an FMI 3.0 co-simulation FMU of the same slave class (pythonfmu3 and
    :mod:`fmu_common.fmi3_adapter`; see :func:`_build_into3`).

    ``config`` is written to ``resources/railtrack_build.json`` (build-time options such
    as the number of load points, with the source hash and the modelDescription's GUID, which
    the slave checks serialised states against); ``specs`` must be the table the slave registers for
    that config (used to add units). ``dependencies`` (output name -> the inputs it depends
    on directly; [] = none) is written into ModelStructure, see declare_output_dependencies.
    ``default_experiment`` (startTime, stopTime, stepSize [s]; default DEFAULT_EXPERIMENT) is
    written as the DefaultExperiment.
    """
    script, final = Path(script).resolve(), Path(dest).resolve()
    final.parent.mkdir(parents=True, exist_ok=True)
    # written aside and renamed into place: an FMU in ``dest`` is whole, even if the build is killed
    dest = final.with_name(f".{final.name}.{os.getpid()}.tmp")
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version = {fmi_version!r} is not one of [2, 3]")
    try:
        if fmi_version == 3:
            _build_into3(script, dest, packages, config, specs, default_experiment, dependencies)
        else:
            _build_into(script, dest, packages, config, specs, error_proxy, default_experiment, dependencies)
        os.replace(dest, final)
    finally:
        if dest.exists():
            dest.unlink()
    return final


def _stage_resources(tmp: Path, script: Path, packages: Sequence[Path], config: dict) -> tuple[dict, list[Path]]:
    """The build configuration (``config`` with the sources' digests) and the files every FMU
    carries in its resources besides its packages: railtrack_build.json, requirements.txt and
    the building Python's settings, written into ``tmp``. FileNotFoundError for a missing package."""
    for p in packages:
        if not p.exists():
            raise FileNotFoundError(f"{p} (to bundle into the FMU) does not exist")
    full = dict(config, source_hash=source_hash(packages), package_hashes=package_hashes([*packages, script]))
    files = {CONFIG_FILE: json.dumps(full, indent=1), "requirements.txt": REQUIREMENTS, PYTHON_FILE: settings_text()}
    for name, text in files.items():
        (tmp / name).write_text(text, encoding="utf-8")
    return full, [tmp / name for name in files]


def _final_items(zin: zipfile.ZipFile, full: dict):
    """(name, data) of the builder's FMU without caches, the build configuration ``full``
    (with the modelDescription's GUID) written into it."""
    for item in zin.infolist():
        name = item.filename
        if "__pycache__" in name:
            continue
        data = zin.read(name)
        if name == f"resources/{CONFIG_FILE}":
            data = json.dumps(full, indent=1).encode("utf-8")
        yield name, data


def _build_into(script: Path, dest: Path, packages, config, specs, error_proxy, default_experiment,
                dependencies) -> None:
    """The build of :func:`build_fmu` into ``dest``."""
    packages = [Path(p).resolve() for p in packages]
    with tempfile.TemporaryDirectory(prefix="railtrack_build_") as tmp:
        tmp = Path(tmp)
        full, staged = _stage_resources(tmp, script, packages, config or {})
        cfg, req, py = staged
        raw = FmuBuilder.build_FMU(
            script,
            dest=tmp / "raw.fmu",
            project_files=packages + [cfg, req, py],
            canGetAndSetFMUstate=True,
            canSerializeFMUstate=True,
        )
        sys.modules.pop(script.stem, None)
        with zipfile.ZipFile(raw) as zin:
            md = zin.read("modelDescription.xml")
            model_id = ET.fromstring(md).find("CoSimulation").get("modelIdentifier")
            full["guid"] = ET.fromstring(md).get("guid")
            proxy = _compile_proxy(model_id, tmp, _derivative_map(md, specs)) if error_proxy else None
            with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
                for name, data in _final_items(zin, full):
                    if name == "modelDescription.xml":
                        # input derivatives need the proxy (pythonfmu's binary has no such function)
                        data = _finish_model_description(data, specs, experiment=default_experiment,
                                                         interpolate=proxy is not None and bool(derivative_pairs(specs)))
                    if proxy is not None and name.startswith("binaries/") and not name.startswith("binaries/linux64/"):
                        continue   # pythonfmu's library for another platform: it lacks what the proxy declares
                    if proxy is not None and name == f"binaries/linux64/{model_id}.so":
                        zout.writestr(f"binaries/linux64/{model_id}{INNER_SUFFIX}.so", data)
                        zout.write(proxy, name)
                        continue
                    zout.writestr(name, data)
    if dependencies is not None:
        declare_output_dependencies(dest, dependencies)


#: the FMI 3.0 entry script of an FMU: the FMI 2.0 slave class behind the adapter (pythonfmu3
#: finds the class whose bases name Fmi3Slave)
_FMI3_ENTRY = '''"""FMI 3.0 entry of the {cls} FMU: the FMI 2.0 slave {module}.{cls} behind fmu_common.fmi3_adapter."""
from pythonfmu3 import Fmi3Slave

from fmu_common.fmi3_adapter import Fmi3Adapter
from {module} import {cls} as _Fmi2Slave


class {cls}(Fmi3Adapter, Fmi3Slave):
    SLAVE = _Fmi2Slave
'''


def _slave_class_name(script: Path) -> str:
    """The slave class of an FMU script: the class whose name is the script's file name in
    CamelCase (railtrack_track.py: RailtrackTrack), as every FMU script of the project names it."""
    return "".join(part.capitalize() for part in script.stem.split("_"))


def _finish_model_description3(xml_bytes: bytes, specs: Sequence[VarSpec], experiment: Mapping[str, float] | None,
                               dependencies: Mapping[str, Sequence[str]] | None) -> bytes:
    """FMI 3.0: units (``unit`` and UnitDefinitions), min/max, the DefaultExperiment, and the
    outputs' dependencies by value reference."""
    root = ET.fromstring(xml_bytes)
    table = {s.name: s for s in specs}
    variables = root.find("ModelVariables")
    vr_of = {v.get("name"): v.get("valueReference") for v in variables}
    used = set()
    for var in variables:
        spec = table.get(var.get("name"))
        if spec is None:
            continue
        if spec.type == "Real" and spec.unit:
            var.set("unit", spec.unit)
            used.add(spec.unit)
        for key, value in range_attributes(spec).items():
            var.set(key, value)
    children = [c.tag for c in root]
    for old in ("UnitDefinitions", "DefaultExperiment"):
        el = root.find(old)
        if el is not None:
            root.remove(el)
    children = [c.tag for c in root]
    pos = max(i for i, tag in enumerate(children) if tag in ("ModelExchange", "CoSimulation", "ScheduledExecution")) + 1
    if used:
        ud = ET.Element("UnitDefinitions")
        for u in sorted(used):
            ET.SubElement(ud, "Unit", name=u)
        root.insert(pos, ud)
    experiment = DEFAULT_EXPERIMENT if experiment is None else experiment
    if experiment:
        de = ET.Element("DefaultExperiment", {k: repr(float(v)) for k, v in experiment.items()})
        root.insert([c.tag for c in root].index("ModelVariables"), de)
    if dependencies is not None:
        for out in root.find("ModelStructure").findall("Output"):
            name = next(n for n, vr in vr_of.items() if vr == out.get("valueReference"))
            if name not in dependencies:
                raise ValueError(f"no dependencies declared for the output {name!r}")
            deps = [vr_of[n] for n in dependencies[name]]
            out.set("dependencies", " ".join(deps))
            out.set("dependenciesKind", " ".join(["dependent"] * len(deps)))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _build_into3(script: Path, dest: Path, packages, config, specs, default_experiment, dependencies) -> None:
    """The FMI 3.0 build of :func:`build_fmu` into ``dest``: pythonfmu3 builds an entry script
    that runs the FMI 2.0 slave class of ``script`` (bundled beside it, with pythonfmu for its
    base class) through :class:`fmu_common.fmi3_adapter.Fmi3Adapter`; the modelDescription is
    finished as in FMI 2.0. On Linux with gcc the FMI 3.0 proxy (error_proxy3.c: the Python
    start in any host, fmi3Error for a logged error) becomes the x86_64-linux binary, with
    pythonfmu3's library beside it; pythonfmu3's Windows library stays (it implements what the
    modelDescription declares: FMI 3.0 has no input derivatives to declare)."""
    # deferred: the packages' folders, for FMI 3.0 builds only
    import pythonfmu
    import pythonfmu3

    if not (Path(pythonfmu3.__file__).parent / "resources" / "binaries").is_dir():
        raise RuntimeError(
            f"pythonfmu3 was imported from {Path(pythonfmu3.__file__).parent}, the resources folder of an FMU loaded "
            "in this process, which has no binaries to build with: build the FMUs before loading any FMI 3.0 "
            "pythonfmu FMU in-process")

    packages = [Path(p).resolve() for p in packages]
    with tempfile.TemporaryDirectory(prefix="railtrack_build3_") as tmp:
        tmp = Path(tmp)
        cls = _slave_class_name(script)
        entry = tmp / f"{script.stem}_fmi3.py"
        entry.write_text(_FMI3_ENTRY.format(cls=cls, module=script.stem), encoding="utf-8")
        full, staged = _stage_resources(tmp, script, packages, dict(config or {}, fmi_version=3))
        base = tmp / "pythonfmu"   # pythonfmu's Python sources, for the FMI 2.0 slave's base class (not its binaries)
        shutil.copytree(Path(pythonfmu.__file__).parent, base, ignore=shutil.ignore_patterns("resources", "__pycache__"))
        raw = Fmu3Builder.build_FMU(
            entry, dest=tmp / "raw.fmu",
            project_files=packages + [script, base, *staged],
            canGetAndSetFMUState=True, canSerializeFMUState=True,
        )
        for name in (entry.stem, script.stem):
            sys.modules.pop(name, None)
        with zipfile.ZipFile(raw) as zin:
            md = zin.read("modelDescription.xml")
            full["guid"] = ET.fromstring(md).get("instantiationToken")
            model_id = ET.fromstring(md).find("CoSimulation").get("modelIdentifier")
            proxy = _compile_proxy3(model_id, tmp)
            with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
                for name, data in _final_items(zin, full):
                    if name == "modelDescription.xml":
                        data = _finish_model_description3(data, specs, default_experiment, dependencies)
                    if proxy is not None and name == f"binaries/x86_64-linux/{model_id}.so":
                        zout.writestr(f"binaries/x86_64-linux/{model_id}{INNER_SUFFIX}.so", data)
                        zout.write(proxy, name)
                        continue
                    zout.writestr(name, data)


def fmu_file_name(name: str, fmi_version: int) -> str:
    """The file name of an FMU's FMI ``fmi_version`` build: ``name`` for FMI 2.0, with ``_fmi3``
    before ``.fmu`` for FMI 3.0 (track.fmu, track_fmi3.fmu)."""
    return name if fmi_version == 2 else name.removesuffix(".fmu") + "_fmi3.fmu"


def package_dir(module) -> Path:
    """Directory of an imported package (for ``packages=``)."""
    return Path(os.path.dirname(module.__file__))
