"""SSP 1.0 export of track + vehicle + contact: the case parameter sets, the wiring, the XML
(SSD, SSV) and the archive; and reading an archive back (see :mod:`orchestrator.interop.ssp`)."""
from __future__ import annotations

import math
import re
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

from fmpy.ssp.ssd import find_components, read_ssd

from fmu_common.build import fmu_file_name
from fmu_contact.build import CONTACT_FMU, build_contact_fmu
from orchestrator.cosim.fmu_io import read_description
from orchestrator.cosim.fmu_pair import indexed_count
from orchestrator.cosim.fmu_pair import wheel_count as vehicle_wheel_count
from orchestrator.cosim.scenario import Scenario
from orchestrator.experiments.cases import LOAD_FREQUENCY_HZ, PAPER_CASES, TrackCase
from orchestrator.interop.ssp_static import component_parameters, compute_static_start, vehicle_components

NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
NS_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
FMU_MIME = "application/x-fmu-sharedlibrary"
COMPONENTS = ("track", "vehicle", "contact")
"""The components of a one-vehicle package (a train's: track, vehicle1 ... vehicleK, contact)."""
DEFAULT_CASE = "HMA-RFI_17C"
#: communication step written into the DefaultExperiment [s] (see docs/toolchains.md, "Accuracy")
DEFAULT_SSP_STEP = 5e-6
#: SI base-unit exponents of the connector units
_UNITS = {"m": {"m": 1}, "N": {"kg": 1, "m": 1, "s": -2}, "m/s": {"m": 1, "s": -1},
          "N/s": {"kg": 1, "m": 1, "s": -3}}


# ----------------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class SspCase:
    """A named track variant: ``track_parameters`` override the scenario's (FMU names, SI);
    ``track_case``: the :class:`~orchestrator.experiments.cases.TrackCase` of the catalogue it is made from."""

    name: str
    track_parameters: Mapping[str, float | int]
    description: str
    track_case: TrackCase | None = None


def standard_cases(load_frequency_hz: float = LOAD_FREQUENCY_HZ) -> tuple[SspCase, ...]:
    """The catalogue's cases (:data:`orchestrator.experiments.cases.PAPER_CASES`): HMA-RFI and DAR1.5
    sub-ballast at 10/17/25 degC (parameters at ``load_frequency_hz`` [Hz]) and the OCL."""
    return tuple(
        SspCase(tc.ssp_name, tc.track_parameters(load_frequency_hz),
                tc.description + ("" if tc.is_reference else f", {load_frequency_hz:g} Hz"), tc)
        for tc in PAPER_CASES)


def case_scenario(sc: Scenario, case: SspCase) -> Scenario:
    """The scenario with the case's track parameters applied."""
    return sc.with_(track_parameters={**sc.track_parameters, **dict(case.track_parameters)})



# ----------------------------------------------------------------------------------- wiring
def connections(n_wheels: int, force_rates: bool = True,
                vehicles: Sequence[tuple[str, int]] | None = None) -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) for every wire;
    ``force_rates``: with the contact[j].force_rate wires to the track and the vehicles;
    ``vehicles``: (component, wheel count) front to back (default one ``vehicle`` with all
    ``n_wheels``): a train's wheel j of vehicle v is the track's load point and the contact FMU's
    contact J, numbered front to back over the train."""
    groups = list(vehicles) if vehicles is not None else [("vehicle", n_wheels)]
    if sum(c for _, c in groups) != n_wheels:
        raise ValueError(f"the vehicles' wheels {[c for _, c in groups]} do not add up to {n_wheels}")
    out = []
    J = 0
    for comp, count in groups:
        for j in range(1, count + 1):
            J += 1
            out += [
                (comp, f"wheel[{j}].displacement", "contact", f"contact[{J}].wheel_displacement"),
                (comp, f"wheel[{j}].velocity", "contact", f"contact[{J}].wheel_velocity"),
                (comp, f"wheel[{j}].x", "contact", f"contact[{J}].x"),
                (comp, f"wheel[{j}].x", "track", f"load[{J}].x"),
                ("track", f"load[{J}].displacement", "contact", f"contact[{J}].rail_displacement"),
                ("track", f"load[{J}].velocity", "contact", f"contact[{J}].rail_velocity"),
                ("track", f"load[{J}].slope", "contact", f"contact[{J}].rail_slope"),
                ("contact", f"contact[{J}].force", "track", f"load[{J}].force"),
                ("contact", f"contact[{J}].force", comp, f"wheel[{j}].force"),
            ]
            if force_rates:
                out += [
                    ("contact", f"contact[{J}].force_rate", "track", f"load[{J}].force_rate"),
                    ("contact", f"contact[{J}].force_rate", comp, f"wheel[{j}].force_rate"),
                ]
    return out


def is_rate_wire(wire: tuple[str, str, str, str]) -> bool:
    """True for a wire into a force-rate input (the first-order hold of the force)."""
    return wire[3].endswith(".force_rate")


def observed_outputs(n_wheels: int) -> dict[str, list[str]]:
    """Unconnected outputs declared as connectors (recorded by SSP hosts such as fmpy)."""
    return {"contact": [f"contact[{j}].{q}" for j in range(1, n_wheels + 1)
                        for q in ("force_rate", "irregularity", "compression")]}


# ----------------------------------------------------------------------------------- XML
def _fmt(value: object, vtype: str) -> str:
    if vtype == "Boolean":
        return "true" if bool(value) else "false"
    if vtype in ("Integer", "Enumeration"):
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"value {value!r} is not an integer")
        return str(int(value))
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"value {value!r} is not finite")
    return repr(v)  # shortest repr: round-trips to the same double


def _xml(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def parameter_set_xml(name: str, values: Mapping[str, object], variables: Mapping[str, object]) -> bytes:
    """An .ssv ParameterSet named ``name``; ``variables``: the FMU's modelVariables by name
    (types and units come from there). ValueError for a name the FMU lacks."""
    missing = [k for k in values if k not in variables]
    if missing:
        raise ValueError(f"parameter set {name!r}: no such FMU variable(s): {', '.join(missing)}")
    root = ET.Element("ssv:ParameterSet", {"xmlns:ssv": NS_SSV, "xmlns:ssc": NS_SSC, "version": "1.0",
                                           "name": name})
    params = ET.SubElement(root, "ssv:Parameters")
    for key, value in values.items():
        var = variables[key]
        p = ET.SubElement(params, "ssv:Parameter", {"name": key})
        attrs = {"value": _fmt(value, var.type)}
        if var.type == "Real" and getattr(var, "unit", None):
            attrs["unit"] = var.unit
        ET.SubElement(p, f"ssv:{'Integer' if var.type == 'Enumeration' else var.type}", attrs)
    return _xml(root)


def system_structure_xml(name: str, sources: Mapping[str, str], variables: Mapping[str, Mapping[str, object]],
                         wires: Sequence[tuple[str, str, str, str]], observed: Mapping[str, Sequence[str]],
                         bindings: Mapping[str, str], start_time: float, stop_time: float, step: float,
                         description: str = "") -> bytes:
    """SystemStructure.ssd (SSP 1.0) named ``name`` with one system ``root``. ``sources``: component -> FMU path in the archive;
    ``variables``: component -> modelVariables by name; ``bindings``: component -> .ssv path."""
    root = ET.Element("ssd:SystemStructureDescription", {
        "xmlns:ssd": NS_SSD, "xmlns:ssc": NS_SSC, "xmlns:ssv": NS_SSV, "xmlns:osp": NS_OSP,
        "version": "1.0", "name": name, "generationTool": "railtrack-cosim (orchestrator.interop.ssp)"})
    system = ET.SubElement(root, "ssd:System", {"name": "root", "description": description} if description
                           else {"name": "root"})
    elements = ET.SubElement(system, "ssd:Elements")
    kinds: dict[str, dict[str, str]] = {c: {} for c in sources}
    for a, ca, b, cb in wires:
        kinds[a][ca] = "output"
        kinds[b][cb] = "input"
    for comp, names in observed.items():
        for n in names:
            kinds[comp].setdefault(n, "output")
    used_units = set()
    for comp, src in sources.items():
        el = ET.SubElement(elements, "ssd:Component", {"name": comp, "type": FMU_MIME, "source": src})
        cons = ET.SubElement(el, "ssd:Connectors")
        for cname, kind in kinds[comp].items():
            var = variables[comp].get(cname)
            if var is None:
                raise ValueError(f"component {comp!r} ({src}) has no variable {cname!r}")
            if var.causality != kind:
                raise ValueError(f"{comp}.{cname} is {var.causality}, the wiring needs an {kind}")
            con = ET.SubElement(cons, "ssd:Connector", {"name": cname, "kind": kind})
            unit = getattr(var, "unit", None)
            attrs = {"unit": unit} if var.type == "Real" and unit in _UNITS else {}
            used_units.update(attrs.values())
            ET.SubElement(con, f"ssc:{var.type}", attrs)
        if comp in bindings:
            pb = ET.SubElement(el, "ssd:ParameterBindings")
            ET.SubElement(pb, "ssd:ParameterBinding", {"source": bindings[comp]})
    conns = ET.SubElement(system, "ssd:Connections")
    for a, ca, b, cb in wires:
        ET.SubElement(conns, "ssd:Connection", {"startElement": a, "startConnector": ca,
                                                "endElement": b, "endConnector": cb})
    if used_units:
        units = ET.SubElement(root, "ssd:Units")
        for u in sorted(used_units):
            unit = ET.SubElement(units, "ssc:Unit", {"name": u})
            ET.SubElement(unit, "ssc:BaseUnit", {k: str(v) for k, v in _UNITS[u].items()})
    de = ET.SubElement(root, "ssd:DefaultExperiment", {"startTime": repr(float(start_time)),
                                                        "stopTime": repr(float(stop_time))})
    ann = ET.SubElement(ET.SubElement(de, "ssd:Annotations"), "ssc:Annotation", {"type": "com.opensimulationplatform"})
    alg = ET.SubElement(ann, "osp:Algorithm")
    ET.SubElement(alg, "osp:FixedStepAlgorithm", {"baseStepSize": repr(float(step))})
    return _xml(root)


# ----------------------------------------------------------------------------------- export
def _case_dir(case: str) -> str:
    if not re.fullmatch(r"[A-Za-z0-9._-]+", case):
        raise ValueError(f"case name {case!r}: use letters, digits, '.', '_', '-' only")
    return f"resources/parameters/{case}"


def export_ssp(out: Path = Path("build/railtrack.ssp"), scenario: Scenario | None = None,
               cases: Sequence[SspCase] | None = None, case: str | None = None,
               step: float = DEFAULT_SSP_STEP, stop_time: float | None = None,
               force_rates: bool = True, fmi_version: int = 2) -> Path:
    """Write the SSP archive ``out`` and return its path.

    scenario: vehicle, speed, irregularity, contact, FMU paths (default ``Scenario()``: the
    project's FMUs, N = 160, ALn 668 at 25 m/s, FRA class 6 with a 5 m fade-in);
    cases: track variants (default :func:`standard_cases`), each with its own static start;
    case: the one bound in the SSD (default :data:`DEFAULT_CASE`, or the only case);
    step [s]: communication step of the DefaultExperiment; stop_time [s]: default the
    orchestrator's end time for the pass; force_rates: wire contact[j].force_rate to the
    track's and vehicle's force-rate inputs (first-order hold; False: the forces are held
    over a step); fmi_version: of the contact FMU built for the package (the scenario names the
    track's and vehicles'). ValueError for unknown cases or FMU variables.
    """
    sc = scenario if scenario is not None else Scenario(plots=False)
    cases = tuple(cases) if cases is not None else standard_cases()
    names = [c.name for c in cases]
    if not names or len(set(names)) != len(names):
        raise ValueError(f"cases must be non-empty with unique names; got {names}")
    for n in names:
        _case_dir(n)
    if case is None:
        case = DEFAULT_CASE if DEFAULT_CASE in names else names[0]
    if case not in names:
        raise ValueError(f"case {case!r} is not one of {names}")
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step = {step!r} s must be > 0")
    out = Path(out)
    if out.is_dir():
        raise ValueError(f"--out {out} is a folder: the SSP package is one file (e.g. --out {out / 'railtrack.ssp'})")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="railtrack_ssp_") as tmp:
        # build first: loading pythonfmu FMUs in this process may shadow the packages the builder bundles
        csv = Path(sc.irregularity.csv) if sc.irregularity.kind == "csv" else None
        comps = vehicle_components(sc)
        counts = [vehicle_wheel_count(Path(v.fmu)) for _, v in comps]
        n = sum(counts)
        contact_fmu = build_contact_fmu(Path(tmp) / fmu_file_name(CONTACT_FMU, fmi_version), n, profile_csv=csv,
                                        fmi_version=fmi_version)
        starts = {c.name: compute_static_start(case_scenario(sc, c)) for c in cases}
        paths = {"track": Path(sc.track_fmu), **{name: Path(v.fmu) for name, v in comps}, "contact": contact_fmu}
        components = tuple(paths)
        sources = {c: f"resources/{paths[c].name}" for c in components}
        # one vehicle FMU file may serve several components (a train); it must not be the track's or the contact's
        by_file: dict[str, set] = {}
        for c, src in sources.items():
            by_file.setdefault(src, set()).add(paths[c].resolve())
        if any(len(files) > 1 for files in by_file.values()) or sources["track"] in [
                sources[c] for c in components if c != "track"] or sources["contact"] in [
                sources[c] for c in components if c != "contact"]:
            raise ValueError(f"the track, vehicle and contact FMU files need distinct names; got {sources}")
        variables = {c: {v.name: v for v in read_description(paths[c]).modelVariables} for c in components}
        n_loads = indexed_count(set(variables["track"]), "load", ("x", "force", "displacement"))
        files: dict[str, bytes] = {}
        for c in cases:
            if n_loads < n:
                raise ValueError(f"the vehicles have {n} wheels but the track FMU {sc.track_fmu} has only {n_loads} load "
                                 f"points; rebuild it with `railtrack build --loads {n}`")
            params = component_parameters(case_scenario(sc, c), starts[c.name], n_loads)
            for comp in components:
                files[f"{_case_dir(c.name)}/{comp}.ssv"] = parameter_set_xml(c.name, params[comp], variables[comp])
        bound = {comp: f"{_case_dir(case)}/{comp}.ssv" for comp in components}
        chosen = starts[case]
        t_stop = float(stop_time) if stop_time is not None else chosen.end_time
        desc = next(c.description for c in cases if c.name == case)
        what = "track + vehicle + contact" if not sc.train else f"track + {len(comps)} vehicles + contact"
        ssd = system_structure_xml("railtrack", sources, variables,
                                   connections(n, force_rates, [(name, c) for (name, _), c in zip(comps, counts, strict=True)]),
                                   observed_outputs(n), bound, 0.0, t_stop, step, f"{what}; case {case}: {desc}")
        tmp_out = out.with_suffix(out.suffix + ".part")
        try:   # written aside and renamed into place; nothing is left behind on any failure
            with zipfile.ZipFile(tmp_out, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("SystemStructure.ssd", ssd)
                for src, comp in {sources[c]: c for c in components}.items():   # a shared FMU file once
                    z.write(paths[comp], src)
                for name, data in files.items():
                    z.writestr(name, data)
            tmp_out.replace(out)
        except BaseException:
            if tmp_out.is_file():
                tmp_out.unlink()
            raise
    return out


# ----------------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class Experiment:
    """DefaultExperiment of an SSP: start and stop time [s], communication step [s] (or None)."""

    start_time: float
    stop_time: float
    step: float | None


def read_experiment(ssp: Path) -> Experiment:
    """The DefaultExperiment of ``ssp`` (fmpy's read_ssd does not parse it)."""
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    de = root.find(f"{{{NS_SSD}}}DefaultExperiment")
    if de is None:
        raise ValueError(f"{ssp}: no DefaultExperiment")
    fixed = de.find(f".//{{{NS_OSP}}}FixedStepAlgorithm")
    step = float(fixed.get("baseStepSize")) if fixed is not None else None
    return Experiment(float(de.get("startTime", 0.0)), float(de.get("stopTime")), step)


def component_parameter_sets(ssp: Path) -> dict[str, dict[str, tuple[str, str]]]:
    """component -> {variable: (type, value text)} of the parameter sets bound in the SSD
    (read with fmpy's SSP reader, which validates the SSD and the .ssv files against the SSP 1.0 XSD)."""
    ssd = read_ssd(str(ssp))
    out: dict[str, dict[str, tuple[str, str]]] = {}
    for comp in find_components(ssd.system):
        values: dict[str, tuple[str, str]] = {}
        for binding in comp.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    values[p.name] = (p.type, p.value)
        out[comp.name] = values
    return out


