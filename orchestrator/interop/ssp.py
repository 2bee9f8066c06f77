"""SSP 1.0 package of the coupled system, and external runners (libcosim, fmpy).

``export_ssp(out)`` writes an SSP archive (zip) with

- ``SystemStructure.ssd``: the three components ``track``, ``vehicle``, ``contact`` and the
  wiring of the orchestrator's exchange, per wheel j::

      vehicle.wheel[j].displacement  -> contact.contact[j].wheel_displacement
      vehicle.wheel[j].velocity      -> contact.contact[j].wheel_velocity
      vehicle.wheel[j].x             -> contact.contact[j].x, track.load[j].x
      track.load[j].displacement     -> contact.contact[j].rail_displacement
      track.load[j].velocity         -> contact.contact[j].rail_velocity
      track.load[j].slope            -> contact.contact[j].rail_slope
      contact.contact[j].force       -> track.load[j].force, vehicle.wheel[j].force
      contact.contact[j].force_rate  -> track.load[j].force_rate, vehicle.wheel[j].force_rate

  (the last line only with ``force_rates=True``, the default: the track and vehicle then ramp
  each force over a step at the rate dP/dt of the communication point, a first-order hold;
  without it they hold the force, as the orchestrator's ``jacobi``)

  and a DefaultExperiment (start 0, stop = the orchestrator's end time for the pass, fixed
  communication step in libcosim's ``osp:FixedStepAlgorithm`` annotation);
- ``resources/<fmu>.fmu``: the track and vehicle FMUs of the scenario and a contact FMU built
  for the vehicle's wheel count (FMU Python sources inside; the host needs Python with numpy
  and scipy, see docs/toolchains.md);
- ``resources/parameters/<case>/<component>.ssv``: one parameter set per case (HMA-RFI and
  DAR1.5 sub-ballast at 10/17/25 degC, OCL), written per component because SSP hosts apply
  component-level bindings with bare variable names (libcosim reads nothing else). The SSD
  binds the selected case (``case=``); the other cases' sets are in the archive for hosts or
  users that switch sets.

**Static start.** An external master cannot run the orchestrator's static start (which reads
the vehicle's static loads, solves the track under them, then sets the wheel start
displacements). It is computed offline here with the orchestrator's own code
(:class:`~orchestrator.cosim.coupled.CoupledFmus` on the same FMUs and parameters) and written into
each case's parameter set:

- vehicle: ``x0``, ``speed``, ``wheel[j].displacement_start`` = z_r0 + z_0 + (P_s/C_H)^(2/3),
  ``wheel[j].force`` start = P_s (static wheel loads);
- track: ``start_static = true``, ``load[j].x`` = x_j(t0), ``load[j].force`` = P_s (start
  values of the inputs, for hosts that do not propagate connections in initialisation mode),
  ``load[j].speed`` = the vehicle speed for the wheels in use (0 for unused load points): the
  track moves each load point continuously within a step, as the orchestrator does, from the
  position set at the communication point;
- contact: ``static_start = true`` with ``contact[j].force_start`` = P_s (so the contact
  outputs the static loads during initialisation, and keeps them until its inputs are first
  updated after t0: hosts that do propagate in initialisation mode see the track's
  initialisation-mode output 0 for the rail displacement and would otherwise send a wrong
  load to the track's static solve), ``speed`` (for the irregularity's rate in
  ``contact[j].force_rate``), and input start values z_w0, z_r0, x_j and zero velocities.

Then every FMU starts in the same equilibrium as in ``orchestrator.cosim.run``: at t0 each contact
force equals its static load and nothing accelerates.

**External masters are plain Jacobi.** libcosim's fixed-step algorithm (and fmpy's
``simulate_ssp``) exchange every connection once per step from values read after the step.
The contact FMU sits between the vehicle/track outputs and their force inputs, so the force
(and its rate) applied over [t_k, t_k+1] is computed from the state at t_k-1 (one step of
delay) instead of t_k as in the orchestrator's ``jacobi``. :func:`run_fmpy_master` runs the
same SSP with a Jacobi master that propagates the direct feedthrough (repeats the exchange
until nothing changes): with ``force_rates=False`` (the rate wires left out) it reproduces
``orchestrator.cosim.run(scheme="jacobi")``; with the rate wires it is a first-order-hold Jacobi
master, P(t) = P_k + (dP/dt)_k (t - t_k) over [t_k, t_k+1] (docs/toolchains.md, "Accuracy").
"""
from __future__ import annotations

import math
import re
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from fmu_contact.build import CONTACT_FMU, build_contact_fmu
from fmu_contact.contact import HertzContact, hertz_coefficient
from orchestrator.cosim.coupled import CoupledFmus, indexed_count
from orchestrator.cosim.fmu_io import FmuSlave, read_description, typed_value
from orchestrator.experiments.cases import LOAD_FREQUENCY_HZ, PAPER_CASES, TrackCase
from orchestrator.cosim.run import make_profile, plan_pass, ramped, track_geometry
from orchestrator.cosim.scenario import Scenario

NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
NS_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
FMU_MIME = "application/x-fmu-sharedlibrary"
COMPONENTS = ("track", "vehicle", "contact")
DEFAULT_CASE = "HMA-RFI_17C"
#: communication step written into the DefaultExperiment [s] (see docs/toolchains.md, "Accuracy")
DEFAULT_SSP_STEP = 5e-6
_KINDS = {"none": 0, "fra": 1, "csv": 2}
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


# ----------------------------------------------------------------------------------- static start
@dataclass(frozen=True)
class StaticStart:
    """The coupled static equilibrium at t0 (arrays over wheels; SI, downward +)."""

    x0: float                       # front wheel position [m]
    speed: float                    # [m/s]
    track_length: float             # [m]
    end_time: float                 # end of the pass [s]
    c_h: float                      # Hertz coefficient [N/m^1.5]
    positions: np.ndarray           # x_j(t0) [m]
    static_forces: np.ndarray       # P_j,static [N]
    rail_displacement: np.ndarray   # z_r0 [m]
    irregularity: np.ndarray        # z_0(x_j) [m]
    wheel_displacement: np.ndarray  # z_w0 = z_r0 + z_0 + (P/C_H)^(2/3) [m]

    @property
    def n_wheels(self) -> int:
        return int(self.positions.size)


def compute_static_start(sc: Scenario) -> StaticStart:
    """The orchestrator's static start for ``sc`` (same code path as ``orchestrator.cosim.run``).

    Instantiates the scenario's track and vehicle FMUs with fmpy, reads the vehicle's static
    loads, solves the track under them, adds the Hertz compression; ValueError for a scenario
    that does not fit the track (same checks as ``run``).
    """
    sc.check()
    c_h = sc.c_h if sc.c_h is not None else hertz_coefficient(sc.wheel_radius)
    length, zone = track_geometry(sc)
    base = make_profile(sc, length)
    sysf = CoupledFmus(Path(sc.track_fmu), Path(sc.vehicle_fmu), HertzContact(c_h), base, sc.comm_step)
    try:
        offsets = sysf.enter_initialization(sc.vehicle_parameters)
        plan = plan_pass(sc, offsets, length, zone)
        sysf.profile = ramped(sc, base, plan.x0)
        itf = sysf.initialize(sc.track_parameters, plan.x0, sc.speed)
        forces = sysf.forces(itf)
        static = sysf.static_forces.copy()
    finally:
        sysf.close()
    if not np.allclose(forces, static, rtol=1e-9, atol=0.0):
        raise RuntimeError(f"static start not in equilibrium: Hertz forces {forces} N vs static loads {static} N")
    return StaticStart(
        x0=plan.x0, speed=float(sc.speed), track_length=length, end_time=plan.end_time, c_h=float(c_h),
        positions=itf.x_w.copy(), static_forces=static, rail_displacement=itf.z_r.copy(),
        irregularity=itf.z_0.copy(), wheel_displacement=itf.z_w.copy(),
    )


def component_parameters(sc: Scenario, start: StaticStart, n_loads: int) -> dict[str, dict[str, object]]:
    """Parameter and input start values per component (bare FMU variable names, SI)."""
    n = start.n_wheels
    ir = sc.irregularity
    kind = _KINDS[ir.kind]
    track: dict[str, object] = dict(sc.track_parameters)
    track["start_static"] = True
    for j in range(1, n_loads + 1):
        on = j <= n
        track[f"load[{j}].x"] = float(start.positions[j - 1]) if on else 0.0
        track[f"load[{j}].force"] = float(start.static_forces[j - 1]) if on else 0.0
        track[f"load[{j}].speed"] = start.speed if on else 0.0  # the load moves with the wheel within a step
    vehicle: dict[str, object] = dict(sc.vehicle_parameters)
    vehicle.update(x0=start.x0, speed=start.speed)
    contact: dict[str, object] = {
        "wheel_radius": float(sc.wheel_radius), "c_h": float(sc.c_h) if sc.c_h is not None else 0.0,
        "static_start": True, "irregularity.kind": kind,
        "irregularity.track_class": int(ir.track_class), "irregularity.seed": int(ir.seed),
        "irregularity.realization": int(ir.realization), "irregularity.lambda_min": float(ir.lambda_min),
        "irregularity.lambda_max": float(ir.lambda_max), "irregularity.n_harmonics": int(ir.n_harmonics),
        "irregularity.ramp_start": start.x0,
        "irregularity.ramp": float(ir.ramp) if (ir.ramp > 0 and kind != 0) else 0.0,
        "irregularity.x_min": 0.0, "irregularity.x_max": start.track_length, "speed": start.speed,
    }
    for j in range(1, n + 1):
        i = j - 1
        vehicle[f"wheel[{j}].displacement_start"] = float(start.wheel_displacement[i])
        vehicle[f"wheel[{j}].force"] = float(start.static_forces[i])
        contact[f"contact[{j}].force_start"] = float(start.static_forces[i])
        contact[f"contact[{j}].wheel_displacement"] = float(start.wheel_displacement[i])
        contact[f"contact[{j}].rail_displacement"] = float(start.rail_displacement[i])
        contact[f"contact[{j}].x"] = float(start.positions[i])
        contact[f"contact[{j}].wheel_velocity"] = 0.0  # static start: nothing moves vertically
        contact[f"contact[{j}].rail_velocity"] = 0.0
        contact[f"contact[{j}].rail_slope"] = 0.0  # force_rate is held at 0 during the static start
    return {"track": track, "vehicle": vehicle, "contact": contact}


def vehicle_wheel_count(vehicle_fmu: Path) -> int:
    """Wheel count of a vehicle FMU from its modelDescription (docs/interface.md)."""
    from orchestrator.cosim.coupled import WHEEL_QUANTITIES

    names = {v.name for v in read_description(vehicle_fmu).modelVariables}
    n = indexed_count(names, "wheel", WHEEL_QUANTITIES)
    if n < 1:
        raise ValueError(f"vehicle FMU {vehicle_fmu} has no complete wheel[1] interface (docs/interface.md)")
    return n


def connections(n_wheels: int, force_rates: bool = True) -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) for every wire;
    ``force_rates``: with the contact[j].force_rate wires to the track and the vehicle."""
    out = []
    for j in range(1, n_wheels + 1):
        out += [
            ("vehicle", f"wheel[{j}].displacement", "contact", f"contact[{j}].wheel_displacement"),
            ("vehicle", f"wheel[{j}].velocity", "contact", f"contact[{j}].wheel_velocity"),
            ("vehicle", f"wheel[{j}].x", "contact", f"contact[{j}].x"),
            ("vehicle", f"wheel[{j}].x", "track", f"load[{j}].x"),
            ("track", f"load[{j}].displacement", "contact", f"contact[{j}].rail_displacement"),
            ("track", f"load[{j}].velocity", "contact", f"contact[{j}].rail_velocity"),
            ("track", f"load[{j}].slope", "contact", f"contact[{j}].rail_slope"),
            ("contact", f"contact[{j}].force", "track", f"load[{j}].force"),
            ("contact", f"contact[{j}].force", "vehicle", f"wheel[{j}].force"),
        ]
        if force_rates:
            out += [
                ("contact", f"contact[{j}].force_rate", "track", f"load[{j}].force_rate"),
                ("contact", f"contact[{j}].force_rate", "vehicle", f"wheel[{j}].force_rate"),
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
               force_rates: bool = True) -> Path:
    """Write the SSP archive ``out`` and return its path.

    scenario: vehicle, speed, irregularity, contact, FMU paths (default ``Scenario()``: the
    FMUs in build/, N = 160, ALn 668 at 25 m/s, FRA class 6 with a 5 m fade-in);
    cases: track variants (default :func:`standard_cases`), each with its own static start;
    case: the one bound in the SSD (default :data:`DEFAULT_CASE`, or the only case);
    step [s]: communication step of the DefaultExperiment; stop_time [s]: default the
    orchestrator's end time for the pass; force_rates: wire contact[j].force_rate to the
    track's and vehicle's force-rate inputs (first-order hold; False: the forces are held
    over a step). ValueError for unknown cases or FMU variables.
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
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="railtrack_ssp_") as tmp:
        # build first: loading pythonfmu FMUs in this process may shadow the packages the builder bundles
        csv = Path(sc.irregularity.csv) if sc.irregularity.kind == "csv" else None
        n = vehicle_wheel_count(Path(sc.vehicle_fmu))
        contact_fmu = build_contact_fmu(Path(tmp) / CONTACT_FMU, n, profile_csv=csv)
        starts = {c.name: compute_static_start(case_scenario(sc, c)) for c in cases}
        paths = {"track": Path(sc.track_fmu), "vehicle": Path(sc.vehicle_fmu), "contact": contact_fmu}
        sources = {c: f"resources/{paths[c].name}" for c in COMPONENTS}
        if len(set(sources.values())) != len(sources):
            raise ValueError(f"the track and vehicle FMU files need distinct names; got {sources}")
        variables = {c: {v.name: v for v in read_description(paths[c]).modelVariables} for c in COMPONENTS}
        n_loads = indexed_count(set(variables["track"]), "load", ("x", "force", "displacement"))
        files: dict[str, bytes] = {}
        for c in cases:
            params = component_parameters(case_scenario(sc, c), starts[c.name], n_loads)
            for comp in COMPONENTS:
                files[f"{_case_dir(c.name)}/{comp}.ssv"] = parameter_set_xml(c.name, params[comp], variables[comp])
        bound = {comp: f"{_case_dir(case)}/{comp}.ssv" for comp in COMPONENTS}
        chosen = starts[case]
        t_stop = float(stop_time) if stop_time is not None else chosen.end_time
        desc = next(c.description for c in cases if c.name == case)
        ssd = system_structure_xml("railtrack", sources, variables, connections(n, force_rates), observed_outputs(n), bound,
                                   0.0, t_stop, step, f"track + vehicle + contact; case {case}: {desc}")
        tmp_out = out.with_suffix(out.suffix + ".part")
        with zipfile.ZipFile(tmp_out, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ssd)
            for comp in COMPONENTS:
                z.write(paths[comp], sources[comp])
            for name, data in files.items():
                z.writestr(name, data)
        tmp_out.replace(out)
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
    from fmpy.ssp.ssd import find_components, read_ssd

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


# ----------------------------------------------------------------------------------- runners
@dataclass
class ExternalRun:
    """Contact forces [N] recorded by an external master: ``forces[k, j]`` at ``time[k]`` [s];
    ``final``: outputs read after the last step ("component.variable" -> value, SI)."""

    tool: str
    time: np.ndarray
    forces: np.ndarray
    wall_time: float
    note: str = ""
    final: dict = field(default_factory=dict)

    @property
    def peak(self) -> float:
        """Peak contact force over all wheels and samples [N]."""
        return float(np.max(self.forces))

    @property
    def minimum(self) -> float:
        """Minimum contact force over all wheels and samples [N]."""
        return float(np.min(self.forces))


def _n_wheels(ssp: Path) -> int:
    with zipfile.ZipFile(ssp) as z:
        text = z.read("SystemStructure.ssd").decode("utf-8")
    return len(set(re.findall(r'startConnector="contact\[(\d+)\]\.force"', text)))


def _steps(exp: Experiment, stop_time: float | None, step: float | None) -> tuple[float, int]:
    h = step if step is not None else exp.step
    if h is None or not h > 0:
        raise ValueError("no communication step: pass step= or export the SSP with a FixedStepAlgorithm")
    t_end = stop_time if stop_time is not None else exp.stop_time
    return float(h), int(round((t_end - exp.start_time) / h))


def run_libcosim(ssp: Path, stop_time: float | None = None, step: float | None = None,
                 log_level: str = "warning") -> ExternalRun:
    """Run ``ssp`` in libcosim (libcosimpy, in-process) with its fixed-step (Jacobi) algorithm;
    records contact.contact[j].force after every step with a last-value observer.

    Note the one-step delay of a plain Jacobi exchange through the contact FMU (module
    docstring): the force read after step k was computed from the state at t_k-1.
    ``log_level``: libcosim's output level for the process (trace ... fatal; libcosim's default,
    debug, prints every FMI call).
    """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel[log_level.upper()])

    ssp = Path(ssp)
    exp = read_experiment(ssp)
    h, n_steps = _steps(exp, stop_time, step)
    n = _n_wheels(ssp)
    wall0 = time.perf_counter()
    ex = CosimExecution.from_ssp_file(str(ssp), step_size=round(h * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    idx = ex.slave_index_from_instance_name("contact")
    if idx is None:
        raise RuntimeError(f"{ssp}: libcosim has no slave named 'contact'")
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    vrs = [refs[f"contact[{j}].force"] for j in range(1, n + 1)]
    forces = np.empty((n_steps, n))
    for k in range(n_steps):
        if not ex.step():
            raise RuntimeError(f"libcosim step {k + 1} (t = {exp.start_time + k * h:.6g} s) failed; "
                               "see the FMU's log messages above")
        forces[k] = obs.last_real_values(idx, vrs)
    wall = time.perf_counter() - wall0
    t = exp.start_time + h * np.arange(1, n_steps + 1)
    return ExternalRun("libcosim", t, forces, wall, "fixed_step_algorithm; force after step k = P(t_k-1)")


def fmpy_parameter_set(ssp: Path):
    """The SSD's component parameter bindings as one fmpy ``ParameterSet`` with the
    ``component.variable`` names that ``fmpy.ssp.simulation.simulate_ssp`` expects (it does not
    apply the SSD's bindings by itself)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet

    pset = ParameterSet(name="bound")
    for comp, values in component_parameter_sets(ssp).items():
        for name, (vtype, value) in values.items():
            pset.parameters.append(Parameter(name=f"{comp}.{name}", type=vtype, value=value))
    return pset


def run_fmpy_ssp(ssp: Path, stop_time: float | None = None, step: float | None = None) -> ExternalRun:
    """Run ``ssp`` with ``fmpy.ssp.simulation.simulate_ssp`` (fmpy's own SSP master).

    Limits of fmpy 0.3.x's master (documented in docs/toolchains.md): it applies no parameter
    binding itself (this function passes them as a ParameterSet), does no exchange in
    initialisation mode, and starts every connector at 0.0, so the first step runs with zero
    contact forces and the track's load points at x = 0; the static start is therefore
    broken for one step.
    """
    from fmpy.ssp.simulation import simulate_ssp

    ssp = Path(ssp)
    exp = read_experiment(ssp)
    h, n_steps = _steps(exp, stop_time, step)
    n = _n_wheels(ssp)
    wall0 = time.perf_counter()
    res = simulate_ssp(str(ssp), start_time=exp.start_time, stop_time=exp.start_time + n_steps * h,
                       step_size=h, parameter_set=fmpy_parameter_set(ssp))
    wall = time.perf_counter() - wall0
    forces = np.column_stack([res[f"contact.contact[{j}].force"] for j in range(1, n + 1)])
    return ExternalRun("fmpy.simulate_ssp", res["time"] + h, forces, wall,
                       "connectors start at 0.0: first step without contact forces")


def _component(name: str, fmu_path: Path, params: Mapping[str, tuple[str, str]], start_time: float) -> FmuSlave:
    """One FMU of an SSP (the master's FmuSlave), its bound start values set, in initialisation mode."""
    c = FmuSlave(fmu_path, name)
    c.fmu.setupExperiment(startTime=start_time)
    c.set_start_values({pname: typed_value(vtype, text) for pname, (vtype, text) in params.items()})
    c.fmu.enterInitializationMode()
    return c


#: outputs :func:`run_fmpy_master` reads after the last step by default
FINAL_OUTPUTS = ("track.envelope.max_subgrade_force", "track.envelope.rail.max_acceleration")


def run_fmpy_master(ssp: Path, stop_time: float | None = None, step: float | None = None,
                    feedthrough: bool = True, force_rates: bool = True,
                    final: Sequence[str] = FINAL_OUTPUTS,
                    overrides: Mapping[str, float] | None = None) -> ExternalRun:
    """Run ``ssp`` with a small fixed-step Jacobi master on fmpy's FMU2Slave.

    Reads the SSD with fmpy's SSP reader, applies the bound parameter sets before
    initialisation, exchanges values in initialisation mode (as libcosim does) and once more
    after it, then steps all FMUs from t_k with the inputs of t_k. ``feedthrough=True``: after
    each step the exchange is repeated until no value changes, so values pass through the
    direct-feedthrough contact FMU within the step (the orchestrator's ``jacobi``);
    ``feedthrough=False``: one exchange per step from values read after the step (libcosim's
    algorithm). ``force_rates=False`` leaves out the SSD's wires into the force-rate inputs
    (their start values, 0, stay: the forces are held over each step, as in the orchestrator's
    ``jacobi``); with them the track and vehicle ramp each force at contact[j].force_rate
    (first-order hold). Records contact.contact[j].force at every communication point after
    t0, and the ``final`` outputs ("component.variable") after the last step. ``overrides``:
    "component.variable" -> Real value replacing the bound parameter set's (e.g.
    ``track.load[1].speed``).
    """
    from fmpy import extract
    from fmpy.ssp.ssd import read_ssd

    ssp = Path(ssp)
    exp = read_experiment(ssp)
    h, n_steps = _steps(exp, stop_time, step)
    ssd = read_ssd(str(ssp))
    bound = component_parameter_sets(ssp)
    for name, value in (overrides or {}).items():
        comp, var = name.split(".", 1)
        bound.setdefault(comp, {})[var] = ("Real", repr(float(value)))
    root = Path(extract(str(ssp)))
    comps: dict[str, FmuSlave] = {}
    wall0 = time.perf_counter()
    try:
        for c in ssd.system.elements:
            comps[c.name] = _component(c.name, root / c.source, bound.get(c.name, {}), exp.start_time)
        wires = [(cn.startElement, cn.startConnector, cn.endElement, cn.endConnector) for cn in ssd.system.connections]
        if not force_rates:
            wires = [w for w in wires if not is_rate_wire(w)]
        src_vr = {a: [comps[a].variables[ca].valueReference for (s, ca, _, _) in wires if s == a] for a in comps}
        dst = {b: [(i, comps[b].variables[cb].valueReference) for i, (_, _, e, cb) in enumerate(wires) if e == b]
               for b in comps}
        src_pos: list[tuple[str, int]] = []
        counters = {a: 0 for a in comps}
        for a, _, _, _ in wires:
            src_pos.append((a, counters[a]))
            counters[a] += 1

        def exchange() -> np.ndarray:
            got = {a: comps[a].fmu.getReal(vrs) if vrs else [] for a, vrs in src_vr.items()}
            vals = np.array([got[a][p] for a, p in src_pos])
            for b, targets in dst.items():
                if targets:
                    comps[b].fmu.setReal([vr for _, vr in targets], [float(vals[i]) for i, _ in targets])
            return vals

        def propagate() -> np.ndarray:
            prev = exchange()
            if not feedthrough:
                return prev
            for _ in range(len(comps) + 1):
                vals = exchange()
                if np.array_equal(vals, prev):
                    return vals
                prev = vals
            raise RuntimeError("the exchange does not settle: algebraic loop through direct-feedthrough outputs")

        for _ in range(len(comps)):  # initialisation mode: propagate start values (libcosim does N passes)
            exchange()
        for c in comps.values():
            c.fmu.exitInitializationMode()
        propagate()
        n = _n_wheels(ssp)
        # the force sent to the other FMUs: the first wire leaving contact[j].force
        pick = [next(i for i, w in enumerate(wires) if w[0] == "contact" and w[1] == f"contact[{j}].force")
                for j in range(1, n + 1)]
        forces = np.empty((n_steps, n))
        for k in range(n_steps):
            t = exp.start_time + k * h
            for c in comps.values():
                c.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            forces[k] = propagate()[pick]
        last = {}
        for name in final:
            comp, var = name.split(".", 1)
            last[name] = float(comps[comp].fmu.getReal([comps[comp].variables[var].valueReference])[0])
    finally:
        for c in comps.values():
            c.close()
        shutil.rmtree(root, ignore_errors=True)
    wall = time.perf_counter() - wall0
    t = exp.start_time + h * np.arange(1, n_steps + 1)
    mode = "Jacobi with feedthrough propagation" if feedthrough else "plain Jacobi (one exchange per step)"
    mode += ", first-order hold of the forces" if force_rates and any(map(is_rate_wire, wires)) else ", forces held"
    return ExternalRun("fmpy master", t, forces, wall, mode, last)
