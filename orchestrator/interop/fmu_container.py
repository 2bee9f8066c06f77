"""One FMU of the coupled system per case: an FMU Manipulation Toolbox container (``fmucontainer``)
built from the case's SSP export, with its parameter sets and static start as start values.

The SSP archive of one case (:func:`~orchestrator.interop.ssp_export.export_ssp`) gives the
components, the wiring and the parameter sets; they are written into fmucontainer's own JSON
description (``fmu``, ``link``, ``start``, ``output``) and the toolbox builds the container.
The container is a plain Jacobi master, as libcosim's fixed-step algorithm: every link is
exchanged once per internal step of ``step`` seconds, from values read after the step
(docs/toolchains.md, "Limits and accuracy").

Initialisation. The container leaves the embedded FMUs' initialisation one after the other,
each with its linked inputs from the values computed before it, in the topological order of
the links; a loop is cut before the first FMU of the description, which gets the links'
initial values (zero). The contact FMU is listed first: it is the one that starts right with
zero inputs (``static_start``: it outputs ``contact[j].force_start`` until its inputs are first
updated after t0), so the vehicles get the static wheel loads and the track the wheel
positions and loads of the static start. Listed otherwise, the track would solve its static
start with every load point at x = 0 (a support) and start unloaded.

Every output of every component is an output of the container, named ``<component>.<variable>``
(``track.probe.subgrade_force``, ``contact.contact[1].force``, ``vehicle.body.acceleration``).
"""
from __future__ import annotations

import json
import logging
import re
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from fmpy.ssp.ssd import find_components, read_ssd

from orchestrator.cosim.fmu_io import read_description
from orchestrator.cosim.scenario import Scenario
from orchestrator.interop.ssp_export import (
    DEFAULT_CASE,
    DEFAULT_SSP_STEP,
    component_parameter_sets,
    export_ssp,
    read_experiment,
    standard_cases,
)

#: FMI versions of the container's own interface (its embedded FMUs stay FMI 2.0)
CONTAINER_FMI_VERSIONS = (2, 3)


class ContainerToolMissing(RuntimeError):
    """FMU Manipulation Toolbox is not installed."""


def model_identifier(case: str) -> str:
    """The container's model identifier for ``case``: ``railtrack_<case>`` with every character
    that is not a letter, digit or '_' replaced by '_' (a C identifier)."""
    return "railtrack_" + re.sub(r"[^A-Za-z0-9_]", "_", case)


def embedded_name(component: str) -> str:
    """The file name of a component's FMU inside the container: ``<component>_fmu.fmu``. The
    container names the values on its links after it (``vehicle_fmu.wheel[1].x``, local
    variables), so the outputs can take the components' names without a clash."""
    return f"{component}_fmu.fmu"


def container_description(ssp: Path, name: str, step: float) -> dict:
    """fmucontainer's JSON description of the one-case SSP archive ``ssp``: its FMUs (the contact
    first, see the module docstring) as :func:`embedded_name`, its connections as links, the bound
    parameter sets as start values, every output exposed as ``<component>.<variable>``."""
    ssd = read_ssd(str(ssp))
    comps = {c.name: c.source for c in find_components(ssd.system)}
    order = ["contact", *(c for c in comps if c not in ("contact", "track")), "track"]
    if sorted(order) != sorted(comps):
        raise ValueError(f"{ssp}: expected a track, a contact and vehicle components; got {sorted(comps)}")
    links = [[embedded_name(c.startElement), c.startConnector, embedded_name(c.endElement), c.endConnector]
             for c in ssd.system.connections]
    start = [[embedded_name(comp), name_, value] for comp, values in component_parameter_sets(ssp).items()
             for name_, (_, value) in values.items()]
    outputs = []
    with zipfile.ZipFile(ssp) as z, tempfile.TemporaryDirectory() as d:
        for comp in order:
            fmu = Path(d) / embedded_name(comp)
            fmu.write_bytes(z.read(comps[comp]))
            outputs += [[embedded_name(comp), v.name, f"{comp}.{v.name}"] for v in read_description(fmu).modelVariables
                        if v.causality == "output"]
    return {"name": f"{name}.fmu", "step_size": float(step), "mt": False, "profiling": False, "sequential": False,
            "auto_link": False, "auto_input": False, "auto_output": False, "auto_parameter": False,
            "auto_local": False, "fmu": [embedded_name(c) for c in order], "link": links, "start": start,
            "output": outputs}


def default_experiment(fmu: Path) -> tuple[float, float, float]:
    """(start time, stop time, step) [s] of an FMU's DefaultExperiment."""
    with zipfile.ZipFile(fmu) as z:
        de = ET.fromstring(z.read("modelDescription.xml")).find("DefaultExperiment")
    return tuple(float(de.get(k)) for k in ("startTime", "stopTime", "stepSize"))


def _finish_description(fmu: Path, start: float, stop: float, step: float) -> None:
    """Rewrite the container's modelDescription: the DefaultExperiment (the toolbox writes 0 to
    0.1 s) and its outputs as ``initial="calculated"`` without a start value (the toolbox declares
    them ``exact`` with start 0, and lists them as InitialUnknowns, which FMI 2.0 reserves for
    calculated ones; FMI 3.0 the same)."""
    with zipfile.ZipFile(fmu) as z:
        items = [(i, z.read(i)) for i in z.infolist()]
    md = next(data for i, data in items if i.filename == "modelDescription.xml")
    root = ET.fromstring(md)
    de = root.find("DefaultExperiment")
    if de is None:
        de = ET.Element("DefaultExperiment")
        root.insert([c.tag for c in root].index("ModelVariables"), de)
    de.attrib.clear()
    de.attrib.update({"startTime": repr(float(start)), "stopTime": repr(float(stop)), "stepSize": repr(float(step))})
    for var in root.find("ModelVariables"):
        if var.get("causality") == "output":
            var.set("initial", "calculated")
            var.attrib.pop("start", None)   # FMI 3.0: on the variable; FMI 2.0: on its type element
            for typed in var:
                typed.attrib.pop("start", None)
    xml = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in items:
            z.writestr(info, xml if info.filename == "modelDescription.xml" else data)


def _assembly_class():
    """FMU Manipulation Toolbox's Assembly; ContainerToolMissing when it is not installed."""
    try:
        # deferred: an optional dependency (the `toolchains` extra), needed by this export only
        from fmu_manipulation_toolbox.assembly import Assembly
    except ImportError as exc:
        raise ContainerToolMissing("export-fmu needs FMU Manipulation Toolbox: pip install "
                                   "'fmu-manipulation-toolbox>=2.0' (or the project's '.[toolchains]' extra)") from exc
    return Assembly


def export_fmu(out: Path | None = None, scenario: Scenario | None = None, case: str = DEFAULT_CASE,
               step: float = DEFAULT_SSP_STEP, stop_time: float | None = None, fmi_version: int = 2) -> Path:
    """Write the container FMU of ``case`` to ``out`` (default ``build/<model identifier>.fmu``)
    and return its path: the case's SSP (:func:`~orchestrator.interop.ssp_export.export_ssp`)
    made into one FMU by :func:`container_from_ssp`.

    scenario: vehicle(s), speed, irregularity, contact and FMU paths, as for export_ssp; step
    [s]: the container's internal communication step (the embedded FMUs' exchange); stop_time
    [s]: the DefaultExperiment's stop (default the end of the pass); fmi_version: the
    container's interface, 2 or 3. ValueError for an unknown case or version;
    ContainerToolMissing without the toolbox.
    """
    if fmi_version not in CONTAINER_FMI_VERSIONS:
        raise ValueError(f"fmi_version = {fmi_version!r} is not one of {list(CONTAINER_FMI_VERSIONS)}")
    cases = [c for c in standard_cases() if c.name == case]
    if not cases:
        raise ValueError(f"case {case!r} is not one of {[c.name for c in standard_cases()]}")
    _assembly_class()   # before the SSP's static start: a missing toolbox is said at once
    out = Path(out) if out is not None else Path("build") / f"{model_identifier(case)}.fmu"
    if out.is_dir():
        raise ValueError(f"--out {out} is a folder: the FMU is one file (e.g. --out {out / (model_identifier(case) + '.fmu')})")
    with tempfile.TemporaryDirectory(prefix="railtrack_container_") as tmp:
        ssp = export_ssp(Path(tmp) / "case.ssp", scenario=scenario, cases=cases, case=case, step=step,
                         stop_time=stop_time)
        return container_from_ssp(ssp, out, step, fmi_version)


def container_from_ssp(ssp: Path, out: Path, step: float = DEFAULT_SSP_STEP, fmi_version: int = 2) -> Path:
    """Write the container FMU of a one-case SSP archive (its bound case) to ``out``: the
    description of :func:`container_description`, built by the toolbox, with the SSP's
    DefaultExperiment; ``step`` [s]: the internal communication step."""
    if fmi_version not in CONTAINER_FMI_VERSIONS:
        raise ValueError(f"fmi_version = {fmi_version!r} is not one of {list(CONTAINER_FMI_VERSIONS)}")
    assembly = _assembly_class()
    ssp, out = Path(ssp), Path(out)
    case = next(iter({v for values in _bound_cases(ssp) for v in values}), None)
    name = model_identifier(case or out.stem)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="railtrack_container_") as tmp:
        tmp = Path(tmp)
        exp = read_experiment(ssp)
        desc = container_description(ssp, name, step)
        with zipfile.ZipFile(ssp) as z:
            sources = {c.name: c.source for c in find_components(read_ssd(str(ssp)).system)}
            for comp, src in sources.items():
                (tmp / embedded_name(comp)).write_bytes(z.read(src))
        (tmp / "railtrack.json").write_text(json.dumps(desc, indent=1), encoding="utf-8")
        tool_log = logging.getLogger("fmu_manipulation_toolbox")
        level = tool_log.level
        # its messages: outputs not linked (exposed here), inputs not linked (given start values), the loop
        # cut (see above); a description it cannot build raises
        tool_log.setLevel(logging.CRITICAL)
        try:
            assembly(tmp / "railtrack.json", fmu_directory=tmp).make_fmu(fmi_version=fmi_version)
        finally:
            tool_log.setLevel(level)
        built = tmp / f"{name}.fmu"
        _finish_description(built, exp.start_time, exp.stop_time, step)
        part = out.with_name(f".{out.name}.part")
        try:   # written aside and renamed into place: an FMU at ``out`` is whole
            part.write_bytes(built.read_bytes())
            part.replace(out)
        finally:
            if part.exists():
                part.unlink()
    return out


def _bound_cases(ssp: Path) -> list[set[str]]:
    """The case names of the parameter sets the SSD binds, per component
    (``resources/parameters/<case>/<component>.ssv``)."""
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    return [{b.get("source").split("/")[2]} for b in root.iter() if b.tag.endswith("}ParameterBinding")
            and b.get("source", "").startswith("resources/parameters/")]
