"""Parametric and Monte Carlo sweeps of the co-simulation on Dask, resumable.

A sweep file (TOML, full reference in ``docs/sweeps.md``)::

    mode = "product"                # product of [axes] (default) | "cases": the [[cases]] list
    [base]                          # fixed settings in the scenario schema (orchestrator/cosim/scenario.py),
    end_time = 0.3                  # paths relative to the sweep file
    [base.track]
    fmu = "../build/track.fmu"
    [base.track.parameters]
    n_sleepers = 60
    [axes]                          # a list of values per key (a scalar is one value)
    track_case = ["HMA-RFI", "DAR1.5", "OCL"]
    temperature = [10.0, 25.0]      # [degC], asphalt cases only
    speed = [20.0, 25.0]            # [m/s]
    irregularity_class = [6]        # FRA class 1..6 or "none"
    realizations = 2                # a count n (realisations 0..n-1) or a list of indices
    "track.parameters.K_g" = [78.4e6]   # any scenario key by its dotted path
    [plots]
    outputs = ["max_subgrade_force"]
    x_axis = "speed"
    group_by = "track_case"

API::

    from orchestrator.experiments.sweep import load_sweep, run_sweep, plot_sweep
    res = run_sweep(load_sweep("examples/sweep_small.toml"), "results/sweep/small", workers=2)
    res.rows                        # one dict per case: swept settings, outputs, status
    plot_sweep("results/sweep/small", ["max_subgrade_force"], "speed", "track_case")

Every case is identified by ``case_id``, a hash of its full resolved settings (the FMUs and a
profile CSV by content); its files go to ``DIR/cases/<case_id>/`` and its row to
``DIR/summary.csv``. Only the client writes files: the per-case task :func:`run_case_task`
receives the FMU bytes, runs in a worker-local temporary folder and returns the result files as
data. A rerun skips completed cases; failed cases record ``error.txt`` and run again next time.
"""
from __future__ import annotations

import copy
import csv
import hashlib
import io
import itertools
import json
import math
import os
import shutil
import socket
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

from orchestrator.experiments.cases import LOAD_FREQUENCY_HZ, OCL, TRACK_CASES, TrackCase, resolve_material
from orchestrator.cosim.scenario import (
    _SECTIONS, _TOP, IrregularityConfig, Scenario, as_dict, read_toml, scenario_from_dict, unknown_key,
)

__all__ = [
    "AXES", "TRACK_CASES", "OUTPUTS", "OUTPUT_UNITS", "PlotSpec", "SweepSpec", "SweepCase", "SweepPlan",
    "SweepResult", "load_sweep", "sweep_from_dict", "plan_sweep", "case_id_of", "file_identity", "run_case_task",
    "run_sweep", "read_summary", "plot_sweep",
]

AXES: Mapping[str, str] = MappingProxyType({
    "track_case": "track variant: 'HMA-RFI' or 'DAR1.5' (asphalt beam, layer 1, parameters derived "
                  "from the material at `temperature`) or 'OCL' (over-compacted layer, layer 2)",
    "temperature": "asphalt temperature [degC] (asphalt track cases only)",
    "load_frequency": "load frequency for the asphalt parameters [Hz] (default 2)",
    "speed": "vehicle speed [m/s]",
    "irregularity_class": "FRA class 1..6, or 'none' (no irregularity)",
    "realizations": "irregularity realisations: a count n (0..n-1) or a list of indices",
    "vehicle": "vehicle FMU path (relative to the sweep file)",
    "scheme": "coupling scheme: jacobi | extrapolated | implicit",
    "step": "communication step [s]",
})
"""Named axes; any scenario key can also be swept by its dotted path (``"track.parameters.K_g"``)."""

_TOP_KEYS = ("mode", "name", "base", "axes", "cases", "plots")
_PLOT_KEYS = ("outputs", "x_axis", "group_by", "enabled")
from orchestrator.cosim.coupled import TRACK_LAYERS as _LAYERS  # noqa: E402

OUTPUT_UNITS: Mapping[str, str] = MappingProxyType({
    "peak_contact_force": "N", "min_contact_force": "N", "dynamic_amplification": "-",
    "max_subgrade_force": "N",
    **{f"max_displacement_{k}": "m" for k in _LAYERS},
    **{f"max_acceleration_{k}": "m/s2" for k in _LAYERS},
    "loss_of_contact_events": "-", "loss_of_contact_time": "s",
})
"""summary.csv outputs, SI units (loss of contact: events and time summed over the wheels)."""
OUTPUTS = tuple(OUTPUT_UNITS)
_STATUS_COLUMNS = ("status", "reason")
_TIME_COLUMNS = ("wall_time", "simulated_time")
_NAN = float("nan")


def _dotted_keys() -> list[str]:
    """Every scenario key as a dotted path (parameters tables as ``track.parameters.<name>``)."""
    out = [k for k in sorted(_TOP) if k not in _SECTIONS]
    for sec, keys in _SECTIONS.items():
        out += [f"{sec}.{k}" + (".<name>" if k == "parameters" else "") for k in sorted(keys)]
    return out


def _column(key: str) -> str:
    """summary.csv column of an axis key (``realizations`` -> ``realization``)."""
    return "realization" if key == "realizations" else key


# --------------------------------------------------------------------------- the sweep file


@dataclass(frozen=True)
class PlotSpec:
    """Plots of ``outputs`` against each of ``x_axes`` (None: every swept axis but the
    realisation), one curve per value of ``group_by`` (columns); mean +/- std over the rest."""

    outputs: tuple = ("max_subgrade_force", "peak_contact_force")
    x_axes: tuple | None = None
    group_by: tuple = ()
    enabled: bool = True


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file. ``base``: scenario TOML dict; ``axes``: key -> tuple of values;
    ``cases``: tuple of dicts (key -> tuple of values); ``base_dir``: for relative paths."""

    base: dict
    axes: dict
    cases: tuple = ()
    mode: str = "product"
    plots: PlotSpec = field(default_factory=PlotSpec)
    name: str = "sweep"
    source: str = "dict"
    base_dir: Path | None = None

    @property
    def columns(self) -> list[str]:
        """The swept-settings columns of summary.csv, in file order."""
        keys: list[str] = []
        for group in (*self.cases, self.axes):
            for k in group:
                if _column(k) not in keys:
                    keys.append(_column(k))
        return keys

    def as_dict(self) -> dict:
        return {"name": self.name, "mode": self.mode, "source": self.source, "base": self.base,
                "axes": {k: list(v) for k, v in self.axes.items()},
                "cases": [{k: list(v) for k, v in c.items()} for c in self.cases],
                "columns": self.columns,
                "plots": {"outputs": list(self.plots.outputs), "x_axis": self.plots.x_axes,
                          "group_by": list(self.plots.group_by), "enabled": self.plots.enabled}}


def load_sweep(path: Path | str) -> SweepSpec:
    """Read and check a sweep file (ValueError naming the key for anything malformed)."""
    path = Path(path)
    return sweep_from_dict(read_toml(path, "sweep"), source=str(path), base_dir=path.parent, name=path.stem)


def sweep_from_dict(data: dict, source: str = "dict", base_dir: Path | None = None,
                    name: str = "sweep") -> SweepSpec:
    """Build a SweepSpec from the TOML structure (see the module docstring)."""
    for k in data:
        if k not in _TOP_KEYS:
            raise unknown_key(k, _TOP_KEYS, "the sweep file")
    base = copy.deepcopy(data.get("base", {}))
    if not isinstance(base, dict):
        raise ValueError("[base] must be a table (the scenario schema)")
    try:
        scenario_from_dict(base, source=source, base_dir=base_dir)   # unknown keys, bad values
    except ValueError as exc:
        raise ValueError(f"[base]: {exc}") from None
    base.setdefault("output", {}).setdefault("plots", False)         # no per-case plots unless asked

    axes = _parse_axes(data.get("axes", {}), "[axes]")
    raw_cases = data.get("cases", [])
    if not isinstance(raw_cases, list) or not all(isinstance(c, dict) for c in raw_cases):
        raise ValueError("cases must be an array of tables ([[cases]])")
    mode = data.get("mode", "cases" if raw_cases else "product")
    if mode not in ("product", "cases"):
        raise ValueError(f"mode = {mode!r} is not one of ['cases', 'product']")
    if mode == "product" and raw_cases:
        raise ValueError("mode = 'product' takes no [[cases]]: remove them or set mode = 'cases'")
    if mode == "cases" and not raw_cases:
        raise ValueError("mode = 'cases' needs at least one [[cases]] table")
    cases = tuple(_parse_axes(c, f"[[cases]] #{i + 1}") for i, c in enumerate(raw_cases))
    for i, c in enumerate(cases):
        both = sorted(set(c) & set(axes))
        if both:
            raise ValueError(f"[[cases]] #{i + 1} sets {both[0]!r}, which [axes] also sweeps: set it in one place")
    spec = SweepSpec(base=base, axes=axes, cases=cases, mode=mode, plots=_parse_plots(data.get("plots", {})),
                     name=str(data.get("name", name)), source=source, base_dir=base_dir)
    for col in (*(spec.plots.x_axes or ()), *spec.plots.group_by):
        if col not in spec.columns:
            raise unknown_key(col, spec.columns, "[plots] (the swept columns)")
    return spec


def _axis_target(key: str, where: str) -> tuple:
    """Scenario path an axis key sets (ValueError with the closest valid key if unknown)."""
    named = {"speed": ("vehicle", "speed"), "vehicle": ("vehicle", "fmu"), "scheme": ("scheme",),
             "step": ("step",), "realizations": ("irregularity", "realization"),
             "irregularity_class": ("irregularity", "track_class")}
    if key in AXES:
        return named.get(key, (key,))
    parts = tuple(key.split("."))
    valid = list(AXES) + _dotted_keys()
    if len(parts) == 1 and key in _TOP and key not in _SECTIONS:
        return parts
    if len(parts) >= 2 and parts[0] in _SECTIONS:
        sec, sub = parts[0], parts[1]
        if sub == "parameters" and len(parts) == 3 and parts[2] and sec in ("track", "vehicle"):
            return parts
        if sub in _SECTIONS[sec] and sub != "parameters" and len(parts) == 2:
            return parts
    raise unknown_key(key, valid, where)


def _parse_axes(table: Any, where: str) -> dict:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table")
    out: dict = {}
    targets: dict = {}
    for key, raw in table.items():
        target = _axis_target(key, where)
        if target in targets:
            raise ValueError(f"{where}: {key!r} and {targets[target]!r} set the same scenario key")
        targets[target] = key
        if key == "realizations":
            values = _realizations(raw, where)
        else:
            values = tuple(raw) if isinstance(raw, (list, tuple)) else (raw,)
        if not values:
            raise ValueError(f"{where}: {key!r} has no values")
        for v in values:
            _check_type(key, v, where)
        out[key] = tuple(_canonical(key, v, where) for v in values)
    return out


def _realizations(raw: Any, where: str) -> tuple:
    if isinstance(raw, bool):
        raise ValueError(f"{where}: realizations = {raw!r} must be a count >= 1 or a list of indices >= 0")
    if isinstance(raw, int):
        if raw < 1:
            raise ValueError(f"{where}: realizations = {raw!r} must be a count >= 1 or a list of indices >= 0")
        return tuple(range(raw))
    if isinstance(raw, (list, tuple)) and raw and all(
            isinstance(r, int) and not isinstance(r, bool) and r >= 0 for r in raw):
        return tuple(raw)
    raise ValueError(f"{where}: realizations = {raw!r} must be a count >= 1 or a list of indices >= 0")


def _check_type(key: str, v: Any, where: str) -> None:
    num = isinstance(v, (int, float)) and not isinstance(v, bool)
    ok = {
        "track_case": isinstance(v, str), "vehicle": isinstance(v, str), "scheme": isinstance(v, str),
        "temperature": num, "load_frequency": num, "speed": num, "step": num,
        "irregularity_class": v == "none" or (isinstance(v, int) and not isinstance(v, bool)),
        "realizations": True,
    }.get(key, not isinstance(v, (dict, list)))
    if not ok:
        raise ValueError(f"{where}: {key} value {v!r} has the wrong type ({AXES.get(key, 'a scenario value')})")


def _canonical(key: str, v: Any, where: str) -> Any:
    if key != "track_case":
        return float(v) if key in ("temperature", "load_frequency", "speed", "step") else v

    return resolve_material(v, where)


def _parse_plots(table: Any) -> PlotSpec:
    if not isinstance(table, dict):
        raise ValueError("[plots] must be a table")
    for k in table:
        if k not in _PLOT_KEYS:
            raise unknown_key(k, _PLOT_KEYS, "[plots]")

    def strings(name, default):
        v = table.get(name, default)
        if v is None:
            return None
        v = (v,) if isinstance(v, str) else v
        if not isinstance(v, (list, tuple)) or not all(isinstance(s, str) for s in v):
            raise ValueError(f"[plots] {name} must be a string or a list of strings, got {v!r}")
        return tuple(v)

    outputs = strings("outputs", PlotSpec.outputs)
    for o in outputs:
        if o not in OUTPUT_UNITS:
            raise unknown_key(o, OUTPUT_UNITS, "[plots] outputs")
    return PlotSpec(outputs=outputs, x_axes=strings("x_axis", None), group_by=strings("group_by", ()),
                    enabled=bool(table.get("enabled", True)))


# --------------------------------------------------------------------------- expansion


@dataclass(frozen=True)
class SweepCase:
    """One run of the sweep. ``settings``: column -> value (the swept axes); ``scenario``: the
    resolved, checked Scenario (None if invalid); ``error``: why the case is invalid."""

    case_id: str
    settings: dict
    scenario: Scenario | None = None
    error: str | None = None

    def files(self) -> dict[str, str]:
        """Role -> client-side path of every file the run needs."""
        if self.scenario is None:
            return {}
        out = {"track.fmu": self.scenario.track_fmu, "vehicle.fmu": self.scenario.vehicle_fmu}
        if self.scenario.irregularity.kind == "csv":
            out["profile.csv"] = self.scenario.irregularity.csv
        return out


@dataclass(frozen=True)
class SweepPlan:
    """The distinct cases of a sweep (first occurrence kept) and the bytes of their files
    (path -> bytes), read once on the client."""

    spec: SweepSpec
    cases: tuple
    file_data: dict

    @property
    def invalid(self) -> list[SweepCase]:
        return [c for c in self.cases if c.error is not None]


def _settings_list(spec: SweepSpec) -> list[dict]:
    groups = [{**c, **spec.axes} for c in spec.cases] if spec.mode == "cases" else [spec.axes]
    out = []
    for g in groups:
        keys = list(g)
        for combo in itertools.product(*(g[k] for k in keys)):
            out.append({_column(k): v for k, v in zip(keys, combo, strict=True)})
    return out


def _normalise(settings: dict, spec: SweepSpec) -> dict:
    """Settings with the values that do not apply blanked (temperature of the OCL), so that
    equal runs get equal settings; ValueError for structural mistakes."""
    s = dict(settings)
    tc = s.get("track_case")
    if tc is None:
        for k in ("temperature", "load_frequency"):
            if k in s:
                raise ValueError(f"{k} = {s[k]!r} needs a track_case (HMA-RFI or DAR1.5) to apply to")
    elif tc == OCL:
        for k in ("temperature", "load_frequency"):
            if k in s:
                s[k] = None
    elif s.get("temperature") is None:
        raise ValueError(f"track_case {tc!r} needs a temperature [degC] (add a temperature axis)")
    return s


def _put(data: dict, path: tuple, value: Any) -> None:
    d = data
    for p in path[:-1]:
        d = d.setdefault(p, {})
        if not isinstance(d, dict):
            raise ValueError(f"{'.'.join(path)}: {p!r} is not a table")
    d[path[-1]] = value


def case_scenario(spec: SweepSpec, settings: dict) -> Scenario:
    """The checked Scenario of one case (ValueError naming the setting if invalid)."""
    data = copy.deepcopy(spec.base)
    tc = settings.get("track_case")
    if tc is not None:  # the catalogue's case (orchestrator.experiments.cases), at the swept temperature
        f = settings.get("load_frequency")
        case = TrackCase(tc, None if tc == OCL else float(settings["temperature"]))
        for k, v in case.track_parameters(LOAD_FREQUENCY_HZ if f is None else float(f)).items():
            _put(data, ("track", "parameters", k), v if k == "layer" else float(v))
    for col, value in settings.items():
        key = "realizations" if col == "realization" else col
        if key in ("track_case", "temperature", "load_frequency"):
            continue
        if key == "irregularity_class":
            if value == "none":
                _put(data, ("irregularity", "kind"), "none")
            else:
                _put(data, ("irregularity", "kind"), "fra")
                _put(data, ("irregularity", "track_class"), value)
            continue
        _put(data, _axis_target(key, "[axes]"), value)
    label = ", ".join(f"{k} = {v}" for k, v in settings.items() if v is not None)
    # parameter names are checked against the FMUs' own variables in plan_sweep, values by the
    # FMUs at initialisation (their messages travel with the error: orchestrator.cosim.fmu_io)
    return scenario_from_dict(data, source=f"{spec.source}: {label}", base_dir=spec.base_dir)


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_identity(path: str, data: bytes) -> str:
    """What a case id records of a file: for an FMU built by this project (it carries a build
    record with the hash of its Python sources) the build record, model name and identifier, so
    that rebuilding from the same sources keeps the ids (the builds are not byte-reproducible:
    zip times, GUID); for any other file the SHA-256 of its bytes."""
    if str(path).endswith(".fmu"):
        from fmu_common.build import fmu_config

        from orchestrator.cosim.fmu_io import read_description

        cfg = fmu_config(Path(path))
        if cfg.get("source_hash"):
            md = read_description(Path(path))
            record = {"build": cfg, "model": md.modelName, "identifier": md.coSimulation.modelIdentifier}
            return "build:" + _digest(json.dumps(record, sort_keys=True).encode())
    return _digest(data)


def _plain(x: Any) -> Any:
    """JSON-stable form for hashing: numbers as float, tuples as lists, sorted keys."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in sorted(x.items())}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)


def case_id_of(sc: Scenario, digests: dict[str, str]) -> str:
    """Stable 12-hex-digit id of a run: SHA-256 of every setting that changes its numbers, with
    the FMUs and a profile CSV by content (``digests``: path -> :func:`file_identity`), not by path."""
    d = as_dict(sc)
    for k in ("source", "plots", "step"):   # labels, per-case plots; step is in comm_step
        d.pop(k, None)
    d["track_fmu"] = digests[sc.track_fmu]
    d["vehicle_fmu"] = digests[sc.vehicle_fmu]
    ir = d["irregularity"]
    if ir["kind"] == "none":      # the FRA settings do not matter then
        d["irregularity"] = {"kind": "none"}
    elif ir["kind"] == "csv":
        d["irregularity"] = {"kind": "csv", "csv": digests[sc.irregularity.csv], "ramp": ir["ramp"]}
    else:
        ir["csv"] = None
    payload = json.dumps({"v": 1, "run": _plain(d)}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(payload.encode()).hexdigest()[:12]


def plan_sweep(spec: SweepSpec) -> SweepPlan:
    """Expand, resolve and check every case before anything runs.

    Structural mistakes (an asphalt case without temperature, ...) raise ValueError; a case
    whose values are out of range, names a parameter its FMU lacks or whose file is missing is
    kept with ``error`` set (recorded as failed by :func:`run_sweep`). Duplicate runs (same
    case id, e.g. the OCL at several temperatures) are kept once.
    """
    from orchestrator.cosim.fmu_io import read_description

    file_data: dict[str, bytes] = {}
    digests: dict[str, str] = {}
    names: dict[str, set] = {}
    cases: list[SweepCase] = []
    seen: set = set()

    def load(path: str, what: str) -> None:
        if path in digests:
            return
        try:
            data = Path(path).read_bytes()
        except OSError as exc:
            raise ValueError(f"{what} {path} cannot be read ({exc.strerror or exc}); `railtrack build` "
                             f"writes the FMUs into build/") from None
        file_data[path], digests[path] = data, file_identity(path, data)

    def variables(path: str) -> set:
        if path not in names:
            names[path] = {v.name for v in read_description(Path(path)).modelVariables}
        return names[path]

    for raw in _settings_list(spec):
        settings = _normalise(raw, spec)
        try:
            sc = case_scenario(spec, settings)
            load(sc.track_fmu, "track FMU")
            load(sc.vehicle_fmu, "vehicle FMU")
            if sc.irregularity.kind == "csv":
                load(sc.irregularity.csv, "irregularity profile")
            for what, path, params in (("track", sc.track_fmu, sc.track_parameters),
                                       ("vehicle", sc.vehicle_fmu, sc.vehicle_parameters)):
                known = variables(path)
                for p in params:
                    if p not in known:
                        raise unknown_key(p, known, f"{what}.parameters (the variables of {Path(path).name})")
            cid = case_id_of(sc, digests)
            case = SweepCase(cid, settings, sc)
        except Exception as exc:  # noqa: BLE001 - an invalid case is recorded, the sweep goes on
            payload = json.dumps({"invalid": _plain(settings)}, sort_keys=True)
            cid = "x" + hashlib.sha256(payload.encode()).hexdigest()[:11]
            msg = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
            case = SweepCase(cid, settings, None, msg)
        if case.case_id not in seen:
            seen.add(case.case_id)
            cases.append(case)
    return SweepPlan(spec, tuple(cases), file_data)


def referenced_fmus(spec: SweepSpec) -> set[Path]:
    """Resolved paths of every FMU the sweep names (base and axes), to build missing ones first."""
    out = set()
    d = Scenario()

    def resolve(p: str) -> Path:
        p = Path(p)
        return (p if p.is_absolute() or spec.base_dir is None else spec.base_dir / p).resolve()

    tr, ve = spec.base.get("track", {}), spec.base.get("vehicle", {})
    out.add(resolve(tr["fmu"]) if "fmu" in tr else Path(d.track_fmu).resolve())
    out.add(resolve(ve["fmu"]) if "fmu" in ve else Path(d.vehicle_fmu).resolve())
    for group in (spec.axes, *spec.cases):
        for key in ("vehicle", "vehicle.fmu", "track.fmu"):
            out.update(resolve(v) for v in group.get(key, ()))
    return out


# --------------------------------------------------------------------------- one case (on a worker)


def _scenario_kwargs(sc: Scenario) -> dict:
    d = as_dict(sc)
    d.pop("comm_step")
    return d


def _outputs(summary: dict) -> dict:
    out = {k: _NAN for k in OUTPUTS}
    for k in ("peak_contact_force", "min_contact_force", "dynamic_amplification", "max_subgrade_force"):
        if k in summary:
            out[k] = float(summary[k])
    for layer in _LAYERS:
        out[f"max_displacement_{layer}"] = float(summary.get("max_displacement", {}).get(layer, _NAN))
        out[f"max_acceleration_{layer}"] = float(summary.get("max_abs_acceleration", {}).get(layer, _NAN))
    if summary.get("loss_of_contact_events"):
        out["loss_of_contact_events"] = float(sum(summary["loss_of_contact_events"]))
        out["loss_of_contact_time"] = float(sum(summary["loss_of_contact_time"]))
    return out


def run_case_task(task: dict, files: dict[str, bytes]) -> dict:
    """Run one sweep case on a worker; never raises, writes nothing that outlives the call.

    task: ``case_id``, ``scenario`` (Scenario fields; file paths are the client's, kept as
    labels), ``settings``. files: role ('track.fmu', 'vehicle.fmu', 'profile.csv') -> bytes,
    written into a temporary folder the run uses and deletes. Returns ``case_id``, ``status``
    ('completed', 'failed', 'interrupted'), ``reason``, ``outputs`` (:data:`OUTPUT_UNITS`, NaN
    unless computed), ``wall_time`` [s] (the whole task), ``simulated_time`` [s], ``worker``
    and ``files`` (name -> bytes: summary.json, series.csv, plots, error.txt on failure).
    """
    t0 = time.perf_counter()
    out = {"case_id": task.get("case_id"), "status": "failed", "reason": "", "outputs": {k: _NAN for k in OUTPUTS},
           "wall_time": _NAN, "simulated_time": _NAN, "worker": f"{socket.gethostname()}:{os.getpid()}",
           "files": {}}
    try:
        from orchestrator.cosim.run import run

        with tempfile.TemporaryDirectory(prefix="railtrack-case-") as tmp:
            tmp = Path(tmp)
            for role, data in files.items():
                (tmp / role).write_bytes(data)
            kw = dict(task["scenario"])
            origin = {"track_fmu": kw["track_fmu"], "vehicle_fmu": kw["vehicle_fmu"]}
            irr = dict(kw["irregularity"])
            if irr.get("kind") == "csv":
                origin["csv"] = irr["csv"]
                irr["csv"] = str(tmp / "profile.csv")
            kw.update(track_fmu=str(tmp / "track.fmu"), vehicle_fmu=str(tmp / "vehicle.fmu"),
                      irregularity=IrregularityConfig(**irr), track_parameters=dict(kw["track_parameters"]),
                      vehicle_parameters=dict(kw["vehicle_parameters"]))
            result = run(Scenario(**kw))
            s = result.summary
            # report the client's paths, not the worker's temporary copies
            s["scenario"].update(track_fmu=origin["track_fmu"], vehicle_fmu=origin["vehicle_fmu"])
            if "csv" in origin:
                s["scenario"]["irregularity"]["csv"] = origin["csv"]
            s["fmus"]["track"]["path"], s["fmus"]["vehicle"]["path"] = origin["track_fmu"], origin["vehicle_fmu"]
            s["sweep"] = {"case_id": task.get("case_id"), "settings": task.get("settings", {}), "worker": out["worker"]}
            res_dir = tmp / "result"
            written = result.write(res_dir, plots=bool(kw.get("plots", False)))
            out["files"] = {p.name: p.read_bytes() for p in written}
            out.update(status=s["status"], reason=s.get("reason", ""), outputs=_outputs(s),
                       simulated_time=float(s["simulated_time"]))
            if s["status"] != "completed":
                out["files"]["error.txt"] = f"{s['status']}: {s.get('reason', '')}\n".encode()
    except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - a failed case must not stop the sweep
        out.update(status="interrupted" if isinstance(exc, KeyboardInterrupt) else "failed",
                   reason=f"{type(exc).__name__}: {exc}")
        out["files"]["error.txt"] = f"{out['reason']}\n\n{traceback.format_exc()}".encode()
    out["wall_time"] = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------- the sweep (client)


@dataclass(frozen=True)
class SweepResult:
    """What a call of :func:`run_sweep` did. ``rows``: summary rows of every case recorded so far
    (sweep order); ``ran``/``skipped``/``failed``: case ids run now / completed before / failed
    now; ``pending``: case ids neither completed nor failed (interrupted); wall_time [s]."""

    out_dir: Path
    rows: tuple
    ran: tuple
    skipped: tuple
    failed: tuple
    pending: tuple
    interrupted: bool
    wall_time: float
    plots: tuple = ()

    @property
    def complete(self) -> bool:
        """Every case has completed (now or before)."""
        return not self.pending and all(r["status"] == "completed" for r in self.rows)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _json(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Path):
        return str(x)
    return x


def _columns(spec: SweepSpec) -> list[str]:
    return ["case_id", *spec.columns, *_STATUS_COLUMNS, *OUTPUTS, *_TIME_COLUMNS]


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def _csv_text(columns: list[str], rows: list[dict], header: bool = True) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(columns)
    for r in rows:
        w.writerow([_csv_value(r.get(c)) for c in columns])
    return buf.getvalue()


def _read_record(out_dir: Path, case_id: str) -> dict | None:
    try:
        return json.loads((out_dir / "cases" / case_id / "case.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _write_case(out_dir: Path, case: SweepCase, row: dict, files: dict[str, bytes], extra: dict) -> None:
    """DIR/cases/<id>/ appears complete or not at all (written aside, then renamed)."""
    cases = out_dir / "cases"
    final = cases / case.case_id
    tmp = cases / f".{case.case_id}.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name, data in files.items():
        (tmp / Path(name).name).write_bytes(data)
    record = {"case_id": case.case_id, "settings": case.settings, "row": row,
              "scenario": as_dict(case.scenario) if case.scenario is not None else None,
              "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"), **extra}
    (tmp / "case.json").write_text(json.dumps(_json(record), indent=2), encoding="utf-8")
    if final.exists():
        old = cases / f".{case.case_id}.{os.getpid()}.old"
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, final)


def _row(case: SweepCase, status: str, reason: str, outputs: dict | None = None,
         wall_time: float = _NAN, simulated_time: float = _NAN) -> dict:
    return {"case_id": case.case_id, **case.settings, "status": status, "reason": reason,
            **(outputs or {k: _NAN for k in OUTPUTS}), "wall_time": wall_time, "simulated_time": simulated_time}


def run_sweep(spec: SweepSpec, out_dir: Path | str, *, scheduler: str | None = None, workers: int | None = None,
              executor=None, progress: bool = True, strict: bool = False, force: bool = False,
              plots: bool = True, on_result: Callable[[dict], None] | None = None) -> SweepResult:
    """Run every case of ``spec`` not yet completed in ``out_dir``; never raises for a case.

    scheduler / workers: see :class:`~orchestrator.experiments.parallel.DaskExecutor` (default: a
    LocalCluster with one worker process per core); executor: a started DaskExecutor to use
    instead (left open). strict: raise ValueError before running anything if a case is invalid
    (default: record it as failed and go on). force: rerun completed cases too. plots: the
    sweep file's [plots] at the end. on_result(row): called by the client after each case is
    recorded (a KeyboardInterrupt raised there stops the sweep like Ctrl-C). Ctrl-C stops
    submitting, cancels pending work, keeps what completed and returns ``interrupted = True``.
    """
    from contextlib import nullcontext

    from orchestrator.experiments.parallel import DaskExecutor, Job

    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    plan = plan_sweep(spec)
    if strict and plan.invalid:
        raise ValueError("invalid cases (nothing was run):\n" + "\n".join(
            f"  {c.case_id} {c.settings}: {c.error}" for c in plan.invalid))
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in (out_dir / "cases").glob(".*"):   # left by a sweep killed while writing a case
        shutil.rmtree(stale, ignore_errors=True)
    columns = _columns(spec)
    _atomic_write(out_dir / "sweep.json", json.dumps(_json({
        **spec.as_dict(), "cases_resolved": [{"case_id": c.case_id, "settings": c.settings} for c in plan.cases]}),
        indent=2).encode())

    rows: dict[str, dict] = {}
    skipped, failed, ran = [], [], []
    for c in plan.cases:   # what earlier calls recorded; failed cases are shown until they rerun
        rec = None if force else _read_record(out_dir, c.case_id)
        if rec is not None and isinstance(rec.get("row"), dict):
            rows[c.case_id] = rec["row"]
            if rec["row"].get("status") == "completed":
                skipped.append(c.case_id)
    for c in plan.invalid:
        row = _row(c, "failed", c.error)
        _write_case(out_dir, c, row, {"error.txt": f"invalid case: {c.error}\n".encode()}, {})
        rows[c.case_id] = row
        failed.append(c.case_id)

    summary_path = out_dir / "summary.csv"

    def write_summary() -> None:
        _atomic_write(summary_path, _csv_text(columns, [rows[c.case_id] for c in plan.cases
                                                         if c.case_id in rows]).encode())

    write_summary()
    done_before = set(skipped)
    todo = [c for c in plan.cases if c.error is None and c.case_id not in done_before]
    by_id = {c.case_id: c for c in todo}
    interrupted = False
    n_bad = 0   # failed in this call
    if todo:
        bar = _bar(len(todo), len(skipped), progress)
        try:
            ctx = nullcontext(executor) if executor is not None else DaskExecutor(scheduler, workers)
            with ctx as ex:
                shared: dict[str, Any] = {}
                jobs = []
                for c in todo:
                    for path in c.files().values():
                        if path not in shared:
                            shared[path] = ex.share(plan.file_data[path])
                    task = {"case_id": c.case_id, "scenario": _scenario_kwargs(c.scenario), "settings": c.settings}
                    jobs.append(Job(c.case_id, (task, {role: shared[p] for role, p in c.files().items()})))
                with ex.stream(run_case_task, jobs) as stream:
                    for oc in stream:
                        case = by_id[oc.key]
                        if oc.ok:
                            v = oc.value
                            row = _row(case, v["status"], v["reason"], v["outputs"], v["wall_time"],
                                       v["simulated_time"])
                            files, extra = v["files"], {"worker": v["worker"]}
                        else:   # the task itself died (worker lost, result not deserialisable, ...)
                            row = _row(case, "failed", oc.error)
                            files, extra = {"error.txt": f"{oc.error}\n\n{oc.traceback}".encode()}, {}
                        _write_case(out_dir, case, row, files, extra)
                        rows[case.case_id] = row
                        ran.append(case.case_id)
                        if row["status"] != "completed":
                            failed.append(case.case_id)
                        with open(summary_path, "a", encoding="utf-8") as fh:   # the client is the only writer
                            fh.write(_csv_text(columns, [row], header=False))
                            fh.flush()
                        n_bad += row["status"] != "completed"
                        _bar_update(bar, len(ran) - n_bad, n_bad, len(todo) - len(ran))
                        if on_result is not None:
                            on_result(row)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.close()
    write_summary()
    plot_paths: list[Path] = []
    if plots and spec.plots.enabled and any(r["status"] == "completed" for r in rows.values()):
        plot_paths = plot_sweep(out_dir, spec.plots.outputs, spec.plots.x_axes, spec.plots.group_by or None)
    ordered = tuple(rows[c.case_id] for c in plan.cases if c.case_id in rows)
    pending = tuple(c.case_id for c in plan.cases if c.case_id not in rows)
    return SweepResult(out_dir, ordered, tuple(ran), tuple(skipped), tuple(failed), pending, interrupted,
                       time.perf_counter() - t0, tuple(plot_paths))


def _bar(total: int, before: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    desc = "sweep" + (f" ({before} done before)" if before else "")
    return tqdm(total=total, unit="case", desc=desc, mininterval=0.5, dynamic_ncols=True)


def _bar_update(bar, done: int, failed: int, remaining: int) -> None:
    if bar is None:
        return
    bar.set_postfix(done=done, failed=failed, remaining=remaining, refresh=False)
    bar.update(1)


# --------------------------------------------------------------------------- results and plots


def read_summary(out_dir: Path | str) -> list[dict]:
    """DIR/summary.csv as dicts; numbers as float, blanks as None."""
    rows = []
    with open(Path(out_dir) / "summary.csv", newline="", encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            parsed = {}
            for k, v in r.items():
                if v == "":
                    parsed[k] = None
                    continue
                try:
                    parsed[k] = float(v) if k not in ("case_id", "status", "reason") else v
                except ValueError:
                    parsed[k] = v
            rows.append(parsed)
    return rows


_DISPLAY = {"N": ("kN", 1e-3), "m": ("mm", 1e3)}
_AXIS_UNITS = {"speed": "m/s", "temperature": "°C", "load_frequency": "Hz", "step": "s"}


def plot_sweep(out_dir: Path | str, outputs, x_axis=None, group_by=None) -> list[Path]:
    """Plots of outputs against swept axes from DIR/summary.csv, into DIR/plots/.

    outputs: an output name or a list (:data:`OUTPUT_UNITS`); x_axis: a summary.csv column or a
    list (None: every swept axis of DIR/sweep.json but the realisation); group_by: column(s)
    giving one curve per value. Each point is the mean over the completed rows with that x and
    group (the realisations and any other swept axis), error bars +/- one sample standard
    deviation (ddof = 1). Returns the PNG paths (``<output>_vs_<x>[_by_<group>].png``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out_dir = Path(out_dir)
    outputs = [outputs] if isinstance(outputs, str) else list(outputs)
    groups = [] if group_by is None else ([group_by] if isinstance(group_by, str) else list(group_by))
    try:
        columns = json.loads((out_dir / "sweep.json").read_text(encoding="utf-8"))["columns"]
    except (OSError, ValueError, KeyError):
        columns = []
    if x_axis is None:
        xs = [c for c in columns if c != "realization" and c not in groups]
    else:
        xs = [x_axis] if isinstance(x_axis, str) else list(x_axis)
    rows = [r for r in read_summary(out_dir) if r.get("status") == "completed"]
    if not rows:
        return []
    known = set(rows[0])
    for name in [*outputs, *xs, *groups]:
        if name not in known:
            raise unknown_key(name, known, "the summary.csv columns")
    plot_dir = out_dir / "plots"
    plot_dir.mkdir(exist_ok=True)
    paths = []
    for output in outputs:
        unit = OUTPUT_UNITS.get(output, "")
        shown, factor = _DISPLAY.get(unit, (unit, 1.0))
        for x in xs:
            sel = [r for r in rows if r.get(x) is not None and r.get(output) is not None]
            if not sel:
                continue
            xvals = _unique([r[x] for r in sel])
            numeric = all(isinstance(v, float) for v in xvals)
            xvals = sorted(xvals) if numeric else xvals
            pos = {v: (v if numeric else i) for i, v in enumerate(xvals)}
            fig, ax = plt.subplots(figsize=(7, 4.2))
            keys = _unique([tuple(r.get(g) for g in groups) for r in sel])
            for key in keys:
                sub = [r for r in sel if tuple(r.get(g) for g in groups) == key]
                px, mean, std = [], [], []
                for v in xvals:
                    vals = np.array([r[output] for r in sub if r[x] == v], float) * factor
                    if vals.size:
                        px.append(pos[v])
                        mean.append(vals.mean())
                        std.append(vals.std(ddof=1) if vals.size > 1 else 0.0)
                label = ", ".join(f"{g} = {_fmt(k)}" for g, k in zip(groups, key, strict=True) if k is not None) or None
                ax.errorbar(px, mean, yerr=std, marker="o", capsize=3, lw=1.2, label=label)
            if not numeric:
                ax.set_xticks(range(len(xvals)), [_fmt(v) for v in xvals], rotation=15)
            ax.set_xlabel(f"{x} [{_AXIS_UNITS[x]}]" if x in _AXIS_UNITS else x)
            ax.set_ylabel(f"{output} [{shown}]")
            spread = [c for c in columns if c not in (x, *groups) and len(_unique(r.get(c) for r in sel)) > 1]
            ax.set_title(f"{output} vs {x}" + (f" (mean ± std over {', '.join(spread)})" if spread else ""),
                         fontsize=10)
            ax.grid(alpha=0.3)
            if groups:
                ax.legend(fontsize=8)
            fig.tight_layout()
            name = f"{output}_vs_{_slug(x)}" + (f"_by_{'_'.join(_slug(g) for g in groups)}" if groups else "")
            path = plot_dir / f"{name}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            paths.append(path)
    return paths


def _unique(values) -> list:
    out = []
    for v in values:
        if v not in out:
            out.append(v)
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, str) and ("/" in v or "\\" in v):
        return Path(v).name
    return str(v)


def _slug(s: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in s)
