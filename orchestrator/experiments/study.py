"""The paper's parametric study: seven track cases x R irregularity realisations.

Cases (the paper's sections 5-7): HMA-RFI and DAR1.5 asphalt sub-ballast beams (track FMU
``layer = 1``) at 10, 17 and 25 degC, with m_sb, EI_sb, xi_sb, K_sb, C_sb derived from the
material at T and the 2 Hz load frequency (:func:`orchestrator.asphalt.layer_params.subballast_parameters`),
and the over-compacted layer OCL (``layer = 2``, the paper's Table 2 = the track FMU's defaults).
Every case runs the ALn 668 at 25 m/s over FRA class 6 irregularity realisations
r = 0..R-1 drawn with one seed, so all cases see the same profiles (common random numbers)
and case differences can be judged on per-realisation paired differences.

This module defines the study (settings, cases, tasks, one run, statistics, claims, the
result object); :mod:`orchestrator.experiments.study_report` renders a result and
:mod:`orchestrator.experiments.study_run` runs the study (``run_study``) and writes both. API::

    from orchestrator.experiments.study_run import run_study
    res = run_study("results/study", quick=True)   # -> StudyResult; files in results/study/
    for c in res.claims: print(c.key, c.status)

One run is the plain top-level function :func:`run_case` (dict in, dict out), so any executor
can take it; ``run_study`` runs them on a dask.distributed LocalCluster (``orchestrator.experiments.parallel``). Files written:
``summary.csv``, ``runs.csv``, ``study.json``, ``figure6_deflections.png``,
``figure6d_subgrade_force.png``, ``figure7_accelerations.png``, ``report.md`` and
``runs/<case>_r<k>/summary.json`` (+ ``series.csv``). See ``docs/study.md``.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from orchestrator.asphalt.layer_params import SubballastParameters

from fmu_track.constants import LAYER_KEYS as ELEMENTS  # the track levels: rail, sleeper, ballast, layer3
from orchestrator.cosim.coupling import AUTO  # noqa: E402
from orchestrator.cosim.results import is_completed  # noqa: E402
from orchestrator.experiments.cases import LOAD_FREQUENCY_HZ, MATERIALS, OCL, PAPER_CASES, TEMPERATURES, TrackCase  # noqa: E402

__all__ = [
    "ELEMENTS", "METRICS", "MATERIALS", "TEMPERATURES", "LOAD_FREQUENCY_HZ", "FMU_NAMES",
    "StudySettings", "Case", "study_settings", "study_cases", "make_tasks", "run_case",
    "run_label", "case_name", "CaseStat", "case_statistics", "baseline_statistics", "Comparison",
    "ClaimResult", "paired_relative", "evaluate_claims", "irregularity_share_reading",
    "write_summary_csv", "write_runs_csv", "StudyResult",
    "READINGS", "HEADLINE_READING", "run_settings", "settings_by_run", "distinct_settings",
    "reading_statistics", "refined_values", "summary_metrics", "row_value", "numerical_errors", "decomposition", "self_weight_estimate",
]

"""Track levels reported by the track FMU's envelopes (layer3 = sub-ballast beam or OCL mass)."""
FMU_NAMES = ("track.fmu", "vehicle_aln668.fmu")

# metric key -> (label, display unit, factor from SI to the display unit)
METRICS: dict[str, tuple[str, str, float]] = {
    **{f"max_deflection_{e}": (f"max deflection, {e}", "mm", 1e3) for e in ELEMENTS},
    **{f"max_acceleration_{e}": (f"max |acceleration|, {e}", "m/s2", 1.0) for e in ELEMENTS},
    "max_subgrade_force": ("max force on top of the subgrade", "kN", 1e-3),
    "peak_contact_force": ("peak wheel-rail contact force", "kN", 1e-3),
}
"""Per-run headline numbers (SI in rows; summary.csv in the display units)."""

_NAN = float("nan")


# --------------------------------------------------------------------------- settings and cases


@dataclass(frozen=True)
class StudySettings:
    """Run settings shared by every case.

    realizations R [-]; seed [-] of the FRA irregularity (realisation r uses
    ``default_rng([seed, r])``); track_class (FRA 1..6); n_sleepers N [-] (l = 0.65 N m);
    zone fractions of l [-] (None: FMU default 0.3/0.7); n_modes_* [-] (None: FMU default);
    scheme and step [s] (None: the scheme's default step); end_time [s] (None: planned, rear
    wheel ``margin`` past the zone); speed [m/s]; margin [m]; load_frequency_hz [Hz] for the
    asphalt parameters; output_interval [s] of the recorded series; smooth_baseline: also run
    every case once without irregularity (realisation index -1), for the irregularity-share
    reading of the claims (the part the irregularity adds); refined: also run realisation 0 of
    every case once at ``refine_step_factor`` x the step and ``refine_modes_factor`` x the rail
    and sub-ballast mode counts (the numerical-error estimate); quick: label only.
    """

    realizations: int = 5
    seed: int = 1
    track_class: int = 6
    n_sleepers: int = 160
    zone_start_fraction: float | None = None
    zone_end_fraction: float | None = None
    n_modes_rail: int | None = None
    n_modes_subballast: int | None = None
    scheme: str = AUTO
    step: float | None = None
    end_time: float | None = None
    speed: float = 25.0
    margin: float = 5.0
    load_frequency_hz: float = LOAD_FREQUENCY_HZ
    output_interval: float = 5e-4
    smooth_baseline: bool = True
    refined: bool = True
    refine_step_factor: float = 0.5
    refine_modes_factor: int = 2
    quick: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.realizations, int) and self.realizations >= 1):
            raise ValueError(f"realizations must be an integer >= 1, got {self.realizations!r}")
        if not (isinstance(self.n_sleepers, int) and self.n_sleepers >= 3):
            raise ValueError(f"n_sleepers must be an integer >= 3, got {self.n_sleepers!r}")

    def track_parameters(self) -> dict:
        """Track FMU parameters common to every case (only those that differ from FMU defaults)."""
        out: dict = {"n_sleepers": self.n_sleepers}
        for name in ("zone_start_fraction", "zone_end_fraction", "n_modes_rail", "n_modes_subballast"):
            v = getattr(self, name)
            if v is not None:
                out[name] = v
        return out


def study_settings(quick: bool) -> StudySettings:
    """Quick: R = 1, no smooth-track baseline and no refined runs (7 runs); full: R = 5 plus
    the 7 smooth-track baseline runs and the 7 refined runs (49 runs). Both at the scenario's
    default pass settings (what they are is read back from the runs' summaries), so the quick
    study is exactly the r = 0 slice of the full one."""
    if quick:
        return StudySettings(realizations=1, smooth_baseline=False, refined=False, quick=True)
    return StudySettings()


@dataclass(frozen=True)
class Case:
    """One track variant of the study.

    name: file-safe id (``hma_rfi_10``, ``ocl``); label: for tables and plots; material:
    preset name or None (OCL); temperature_c [degC] or None; layer: track FMU ``layer``
    (1 asphalt beam, 2 lumped OCL); track_parameters: every track FMU parameter the case sets
    (the catalogue's and the study's common ones); subballast: the
    :class:`~orchestrator.asphalt.layer_params.SubballastParameters` used (asphalt only); track_case:
    the :class:`~orchestrator.experiments.cases.TrackCase` of the catalogue it is made from.
    """

    name: str
    label: str
    material: str | None
    temperature_c: float | None
    layer: int
    track_parameters: dict
    subballast: SubballastParameters | None = None
    track_case: TrackCase | None = None

    @property
    def is_reference(self) -> bool:
        """True for the OCL (the comparison track)."""
        return self.material is None


def run_label(case: str, realization: int, variant: str = "standard") -> str:
    """``<case>_r<k>`` for realisation k, ``<case>_smooth`` for the smooth-track baseline (k = -1),
    ``<case>_r<k>_refined`` for a refined run."""
    base = f"{case}_r{realization}" if realization >= 0 else f"{case}_smooth"
    return base if variant in (None, "standard") else f"{base}_{variant}"


def case_name(material: str | None, temperature_c: float | None) -> str:
    """File-safe case id: ``hma_rfi_10``, ``dar1_5_25``, ``ocl`` (:attr:`TrackCase.name`)."""
    return TrackCase(OCL if material is None else material, temperature_c).name


def study_cases(quick: bool, settings: StudySettings | None = None) -> list[Case]:
    """The seven cases of the catalogue (:data:`orchestrator.experiments.cases.PAPER_CASES`), with the
    study's common track parameters (N, zone, modes of ``settings``; ``quick`` picks the
    default settings)."""
    st = settings if settings is not None else study_settings(quick)
    common = st.track_parameters()
    cases = []
    for tc in PAPER_CASES:
        sb = tc.subballast(st.load_frequency_hz)
        cases.append(Case(name=tc.name, label=tc.label, material=None if tc.is_reference else tc.material,
                          temperature_c=tc.temperature_c, layer=tc.layer,
                          track_parameters={**common, **tc.track_parameters(st.load_frequency_hz)},
                          subballast=sb, track_case=tc))
    return cases


def _refined_task(task: dict, settings: StudySettings, out_dir: Path | None) -> dict:
    """The task at refine_step_factor x its communication step and refine_modes_factor x its
    rail and sub-ballast mode counts (both as the scenario would resolve them)."""
    from orchestrator.cosim.run import track_values
    from orchestrator.experiments.run_task import scenario_from_dict

    sc = scenario_from_dict(task["scenario"])
    names = ("n_modes_rail", "n_modes_subballast")
    tp = dict(sc.track_parameters)
    vals = tp if all(n in tp for n in names) else track_values(sc)  # else the FMU's defaults
    for name in names:
        tp[name] = int(settings.refine_modes_factor) * int(vals[name])
    scen = dict(task["scenario"], track_parameters=tp, step=sc.comm_step * settings.refine_step_factor,
                source=task["scenario"]["source"] + ", refined")
    label = run_label(task["case"], task["realization"], "refined")
    return {**task, "variant": "refined", "scenario": scen,
            "run_dir": None if out_dir is None else str(Path(out_dir) / "runs" / label)}


def make_tasks(cases: list[Case], settings: StudySettings, fmu_dir: Path, out_dir: Path | None) -> list[dict]:
    """One plain, picklable task dict per (case, realisation) for :func:`run_case`; with
    ``settings.smooth_baseline`` also one per case on a smooth track (realization = -1); with
    ``settings.refined`` also realisation 0 of every case refined (variant 'refined', first in
    the list: the longest runs start first)."""
    fmu_dir = Path(fmu_dir)
    tasks = []
    indices = ([-1] if settings.smooth_baseline else []) + list(range(settings.realizations))
    for r in indices:
        for c in cases:
            scenario = {
                "track_fmu": str(fmu_dir / "track.fmu"),
                "vehicle_fmu": str(fmu_dir / "vehicle_aln668.fmu"),
                "track_parameters": dict(c.track_parameters),
                "speed": settings.speed, "scheme": settings.scheme, "step": settings.step,
                "end_time": settings.end_time, "margin": settings.margin,
                "output_interval": settings.output_interval, "plots": False,
                "irregularity": ({"kind": "fra", "track_class": settings.track_class,
                                  "seed": settings.seed, "realization": r} if r >= 0 else {"kind": "none"}),
                "source": f"study case {c.name}, " + (f"realisation {r}" if r >= 0 else "smooth track"),
            }
            run_dir = None if out_dir is None else str(Path(out_dir) / "runs" / run_label(c.name, r))
            tasks.append({"case": c.name, "realization": r, "variant": "standard", "run_dir": run_dir,
                          "scenario": scenario})
    if settings.refined:
        tasks = [_refined_task(t, settings, out_dir) for t in tasks if t["realization"] == 0] + tasks
    return tasks


# --------------------------------------------------------------------------- one run


def _num(x) -> float:
    try:
        return float(x) if x is not None else _NAN
    except (TypeError, ValueError):
        return _NAN


def _metrics(summary: dict) -> dict:
    """The METRICS of a completed run's summary (its keys read with []: a renamed key is an
    error, not a silent NaN)."""
    out = {k: _NAN for k in METRICS}
    for e in ELEMENTS:
        out[f"max_deflection_{e}"] = _num(summary["max_displacement"][e])
        out[f"max_acceleration_{e}"] = _num(summary["max_abs_acceleration"][e])
    out["max_subgrade_force"] = _num(summary["max_subgrade_force"])
    out["peak_contact_force"] = _num(summary["peak_contact_force"])
    return out


READINGS: dict[str, str] = {
    "absolute": "absolute, the paper's eqs. 7–9 (sleepers, ballast blocks and the lumped layer carry "
                "their weight; the asphalt beam and the rail are weightless)",
    "absolute_with_beam": "absolute with the asphalt beam's own weight",
    "train_induced": "train-induced (measured from the static equilibrium under self-weight)",
    "irregularity_share": "the part the irregularity adds (case minus its smooth-track baseline)",
}
"""The readings every claim is judged under (key -> description)."""
HEADLINE_READING = "absolute"
"""The paper's own quantity: its eqs. 7-8 carry the gravity terms M_s g and M_b g, eq. 9 none."""
GRAVITY_READINGS = ("absolute", "absolute_with_beam", "train_induced")
DEFLECTION_FORCE = tuple(f"max_deflection_{e}" for e in ELEMENTS) + ("max_subgrade_force",)
"""The metrics gravity changes (accelerations and the contact force are the same in every gravity reading)."""


def _level_metrics(d: dict | None, disp_key: str, force_key: str) -> dict | None:
    """{max_deflection_<layer>, max_subgrade_force} from a summary block with
    ``{disp_key: {layer: m}, force_key: N}`` (None if the block is missing)."""
    if not isinstance(d, dict):
        return None
    disp = d.get(disp_key) or {}
    out = {f"max_deflection_{e}": _num(disp.get(e)) for e in ELEMENTS}
    out["max_subgrade_force"] = _num(d.get(force_key))
    return out


def _reading_metrics(summary: dict, train: dict) -> dict:
    """{reading: {metric: value}} for the gravity readings the summary provides; accelerations
    and the contact force are copied from the train-induced metrics (gravity does not change them)."""
    out = {"train_induced": dict(train)}
    readings = summary.get("readings") or {}
    for name in ("train_induced", "absolute", "absolute_with_beam"):
        lv = _level_metrics(readings.get(name), "max_displacement", "max_subgrade_force")
        if lv is not None:
            out[name] = {**train, **lv}
    return out


def _share_metrics(summary: dict) -> dict:
    """{self_weight, beam_weight, quasi_static: {metric: value}} where the summary has them."""
    out = {}
    for name, dk, fk in (("self_weight", "displacement", "subgrade_force"),
                         ("beam_weight", "displacement", "subgrade_force"),
                         ("quasi_static", "max_displacement", "max_subgrade_force")):
        lv = _level_metrics(summary.get(name), dk, fk)
        if lv is not None:
            out[name] = lv
    return out


_SKIP_VEHICLE = ("wheel[",)  # initial conditions set from the static start, not settings


def run_settings(summary: dict) -> dict:
    """Flat {setting: value} of what a run used, read from its summary: ``scheme``, ``step`` [s],
    ``speed`` [m/s], ``simulated_time`` [s], ``output_interval`` [s], ``irregularity.*``,
    ``track.<parameter>``, ``vehicle.<parameter>`` (the ``effective`` block: set values over
    the FMUs' defaults), ``fmu.track`` / ``fmu.vehicle`` (GUIDs). Without an ``effective``
    block only what the summary states elsewhere (scheme, step, GUIDs, scenario values)."""
    eff = summary.get("effective") or {}
    sc = summary.get("scenario") or {}
    out: dict = {}
    out["scheme"] = eff.get("scheme", summary.get("scheme"))
    out["step"] = eff.get("step", summary.get("step"))
    out["speed"] = eff.get("speed", sc.get("speed"))
    out["simulated_time"] = summary.get("simulated_time")
    out["output_interval"] = eff.get("output_interval", sc.get("output_interval"))
    for k, v in (eff.get("irregularity") or sc.get("irregularity") or {}).items():
        if k in ("kind", "track_class", "seed", "lambda_min", "lambda_max", "n_harmonics", "ramp"):
            out[f"irregularity.{k}"] = v
    track = eff.get("track")
    if track is None:
        track = sc.get("track_parameters") or {}
    for k, v in track.items():
        out[f"track.{k}"] = v
    vehicle = eff.get("vehicle")
    if vehicle is None:
        vehicle = sc.get("vehicle_parameters") or {}
    for k, v in vehicle.items():
        if not k.startswith(_SKIP_VEHICLE):
            out[f"vehicle.{k}"] = v
    fm = summary.get("fmus") or {}
    out["fmu.track"] = eff.get("track_guid", (fm.get("track") or {}).get("guid"))
    out["fmu.vehicle"] = eff.get("vehicle_guid", (fm.get("vehicle") or {}).get("guid"))
    return {k: v for k, v in out.items() if v is not None}


def summary_metrics(summary: dict) -> dict:
    """The :data:`METRICS` (train-induced, SI) of a completed run's summary and its ``readings``
    ({reading: {metric: value}}), as in a :func:`run_case` row (``row_value`` reads them)."""
    m = _metrics(summary)
    return {**m, "readings": _reading_metrics(summary, m)}


def run_case(case_dict: dict) -> dict:
    """Run one (case, realisation) task from :func:`make_tasks`; never raises.

    Returns a row: case, realization, variant, status ('completed', 'failed', 'interrupted'),
    reason, wall_time [s], simulated_time [s], run_dir, and the :data:`METRICS` in SI units
    (NaN unless completed). A bad track parameter fails at the FMU's initialisation, before
    any step, with the FMU's own message in the reason.
    """
    from orchestrator.experiments.run_task import run_scenario

    row = {"case": case_dict.get("case"), "realization": case_dict.get("realization"),
           "variant": case_dict.get("variant", "standard"), "run_dir": case_dict.get("run_dir"),
           **{k: _NAN for k in METRICS}}
    oc = run_scenario(case_dict["scenario"])
    row.update(status=oc.status, reason=oc.reason, wall_time=oc.wall_time, simulated_time=oc.simulated_time)
    s = oc.summary
    if s is not None:
        row["settings"] = run_settings(s)
        if is_completed(s["status"]):
            row.update(_metrics(s))
            row["readings"] = _reading_metrics(s, _metrics(s))
            row.update(_share_metrics(s))
    if not row["run_dir"]:
        return row
    d = Path(row["run_dir"])
    try:
        if oc.result is not None:
            oc.result.write(d, plots=False)
        else:
            d.mkdir(parents=True, exist_ok=True)
            (d / "summary.json").write_text(json.dumps(
                {"status": oc.status, "reason": oc.reason, "task": case_dict}, indent=2, default=str),
                encoding="utf-8")
    except OSError as write_exc:  # keep the run's reason; say what could not be written
        row["reason"] += f" (and {d} could not be written: {write_exc})"
    return row


@dataclass(frozen=True)
class CaseStat:
    """Mean and sample standard deviation (ddof = 1; NaN for n < 2) over the completed
    realisations of one metric, SI units; ``values`` indexed by realisation (NaN = not completed)."""

    values: tuple
    mean: float
    std: float
    n: int


def _is_standard(row: dict) -> bool:
    return row.get("variant", "standard") in (None, "standard")


def row_value(row: dict, metric: str, reading: str = "train_induced") -> float:
    """A run row's metric under a gravity reading (NaN if the run lacks that reading)."""
    if reading == "train_induced":
        return _num(row.get(metric))
    return _num(((row.get("readings") or {}).get(reading) or {}).get(metric))


def case_statistics(rows: list[dict], cases: list[Case], realizations: int,
                    reading: str = "train_induced") -> dict[str, dict[str, CaseStat]]:
    """{case name: {metric: CaseStat}} from the standard run rows (refined runs excluded),
    under a gravity reading (default: train-induced, the metric columns of the rows)."""
    out: dict[str, dict[str, CaseStat]] = {}
    for c in cases:
        per = {}
        for m in METRICS:
            vals = np.full(realizations, np.nan)
            for row in rows:
                if (row["case"] == c.name and is_completed(row["status"]) and _is_standard(row)
                        and row["realization"] is not None and 0 <= row["realization"] < realizations):
                    vals[row["realization"]] = row_value(row, m, reading)
            ok = vals[np.isfinite(vals)]
            per[m] = CaseStat(tuple(float(v) for v in vals), float(ok.mean()) if ok.size else _NAN,
                              float(ok.std(ddof=1)) if ok.size > 1 else _NAN, int(ok.size))
        out[c.name] = per
    return out


def baseline_statistics(rows: list[dict], cases: list[Case]) -> dict[str, dict[str, float]]:
    """{case name: {metric: value}} of the smooth-track runs (realization = -1; NaN if absent)."""
    out = {c.name: {m: _NAN for m in METRICS} for c in cases}
    for row in rows:
        if row["realization"] == -1 and is_completed(row["status"]) and row["case"] in out and _is_standard(row):
            out[row["case"]] = {m: row[m] for m in METRICS}
    return out


# --------------------------------------------------------------------------- claims


def paired_relative(x, y) -> tuple[float, float, int]:
    """Relative difference of means of paired samples and its standard error.

    x, y: per-realisation values (same realisation index = same irregularity profile).
    Uses the realisations where both are finite. Returns (mean(x)/mean(y) - 1,
    std(x - y, ddof=1)/sqrt(n)/mean(y), n); the standard error is NaN for n < 2 (first-order:
    the spread of the reference mean in the denominator is neglected).
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    n = int(ok.sum())
    if n == 0:
        return _NAN, _NAN, 0
    mx, my = float(x[ok].mean()), float(y[ok].mean())
    if my == 0.0:
        return _NAN, _NAN, n
    se = float(np.std(x[ok] - y[ok], ddof=1) / math.sqrt(n) / abs(my)) if n > 1 else _NAN
    return mx / my - 1.0, se, n


@dataclass(frozen=True)
class Comparison:
    """One number a claim is judged on: value [-] against the pass band [low, high] [-].

    se [-]: standard error of value from the paired per-realisation differences (NaN if
    n < 2); n: realisations used; num_err [-]: numerical-error estimate of value, |value on the
    refined runs - value on the standard runs| of realisation 0 (NaN without refined runs).
    """

    label: str
    value: float
    low: float
    high: float
    se: float = _NAN
    n: int = 0
    num_err: float = _NAN

    @property
    def available(self) -> bool:
        return math.isfinite(self.value)

    @property
    def passed(self) -> bool:
        """low <= value <= high (bounds inclusive)."""
        return self.available and self.low <= self.value <= self.high

    @property
    def resolved(self) -> bool | None:
        """|value| > 2 se: the difference exceeds the Monte Carlo spread (None: no spread)."""
        if not (self.available and math.isfinite(self.se)):
            return None
        return abs(self.value) > 2.0 * self.se

    @property
    def margin(self) -> float:
        """Distance of value from the nearest band edge [-] (the decision's margin; NaN if unavailable)."""
        if not self.available:
            return _NAN
        if self.passed:
            return min(self.value - self.low, self.high - self.value)
        return max(self.low - self.value, self.value - self.high)

    @property
    def stat_err(self) -> float:
        """Statistical error used for robustness: 2 se [-] (NaN without a spread estimate)."""
        return 2.0 * self.se

    @property
    def robust(self) -> bool | None:
        """The pass/fail decision holds against both errors: margin > max(2 se, num_err).
        None when either error is not estimated (R < 2, or no refined runs)."""
        if not (self.available and math.isfinite(self.se) and math.isfinite(self.num_err)):
            return None
        return self.margin > max(self.stat_err, self.num_err)


@dataclass(frozen=True)
class ClaimResult:
    """A claim of the paper judged on the study's means: status 'PASS', 'FAIL' or 'N/A'."""

    key: str
    statement: str
    criterion: str
    quantity: str
    comparisons: tuple
    expected: int

    @property
    def available(self) -> list[Comparison]:
        return [c for c in self.comparisons if c.available]

    @property
    def status(self) -> str:
        """FAIL if any available comparison is outside its band, N/A if none is available, else PASS."""
        av = self.available
        if not av:
            return "N/A"
        return "PASS" if all(c.passed for c in av) else "FAIL"

    @property
    def partial(self) -> bool:
        return len(self.available) < self.expected


CLAIM_TEXT = {
    "a": ("HMA-RFI and DAR1.5 give similar deflections at each temperature",
          "|DAR1.5/HMA-RFI - 1| <= 15 % for the max deflection of every element (rail, sleeper, ballast, "
          "layer 3) at 10, 17, 25 °C", "DAR1.5 / HMA-RFI - 1, max deflection"),
    "b": ("the max dynamic force on top of the subgrade is about 40 % lower with an asphalt sub-ballast "
          "than with the OCL", "reduction 1 - F_asphalt/F_OCL in [25 %, 55 %] for every asphalt case",
          "1 - F_asphalt / F_OCL, max subgrade force"),
    "c": ("DAR1.5 gives a slightly larger subgrade force than HMA-RFI",
          "DAR1.5/HMA-RFI - 1 in [0 %, 15 %] for the max subgrade force at every temperature",
          "DAR1.5 / HMA-RFI - 1, max subgrade force"),
    "d": ("the OCL track has slightly larger accelerations than the asphalt tracks",
          "OCL/asphalt - 1 in [0 %, 30 %] for the max |acceleration| of the ballast and of layer 3 "
          "(sub-ballast / OCL), against every asphalt case", "OCL / asphalt - 1, max |acceleration|"),
}
"""claim key -> (the paper's statement, pass criterion, judged quantity)."""


def _vals(stats, name, metric):
    s = stats.get(name, {}).get(metric)
    return np.asarray(s.values, float) if s is not None else np.array([np.nan])


def _rel(x: float, y: float) -> float:
    return x / y - 1.0 if (math.isfinite(x) and math.isfinite(y) and y != 0.0) else _NAN


def evaluate_claims(stats: dict[str, dict[str, CaseStat]], refined: dict | None = None) -> list[ClaimResult]:
    """Judge claims (a)-(d) on the case statistics (see :data:`CLAIM_TEXT`); missing cases
    give unavailable comparisons, and a claim with none available is N/A. refined:
    {case: {metric: value}} of the refined realisation-0 runs (same reading as ``stats``);
    each comparison's num_err is then |value(refined r0) - value(standard r0)|."""
    ocl = "ocl"
    asphalt = [(m, t) for m in MATERIALS for t in TEMPERATURES]
    refined = refined or {}

    def cmp(label, cx, cy, metric, low, high, negate=False):
        x, y = _vals(stats, cx, metric), _vals(stats, cy, metric)
        v, se, n = paired_relative(x, y)
        sign = -1.0 if negate else 1.0
        xr = _num((refined.get(cx) or {}).get(metric))
        yr = _num((refined.get(cy) or {}).get(metric))
        num = abs(sign * _rel(xr, yr) - sign * _rel(float(x[0]), float(y[0])))
        return Comparison(label, sign * v, low, high, se, n, num)

    a, c = [], []
    for t in TEMPERATURES:
        h, d = case_name("HMA-RFI", t), case_name("DAR1.5", t)
        for e in ELEMENTS:
            a.append(cmp(f"{t:g} °C, {e}", d, h, f"max_deflection_{e}", -0.15, 0.15))
        c.append(cmp(f"{t:g} °C", d, h, "max_subgrade_force", 0.0, 0.15))
    b = [cmp(f"{mat} {t:g} °C", case_name(mat, t), ocl, "max_subgrade_force", 0.25, 0.55, negate=True)
         for mat, t in asphalt]
    dd = [cmp(f"vs {mat} {t:g} °C, {e}", ocl, case_name(mat, t), f"max_acceleration_{e}", 0.0, 0.30)
          for mat, t in asphalt for e in ("ballast", "layer3")]
    out = []
    for key, comps in (("a", a), ("b", b), ("c", c), ("d", dd)):
        st, crit, qty = CLAIM_TEXT[key]
        out.append(ClaimResult(key, st, crit, qty, tuple(comps), len(comps)))
    return out


def irregularity_share_reading(stats: dict, baseline: dict) -> list[Comparison]:
    """Secondary reading of claim (b), not its criterion: the reduction of the part of the max
    subgrade force that the irregularity adds, 1 - (F_a - F_a,smooth)/(F_OCL - F_OCL,smooth),
    with the same band [25 %, 55 %]; paired over realisations. Empty without baseline runs."""
    ocl = baseline.get("ocl", {}).get("max_subgrade_force", _NAN)
    if not math.isfinite(ocl):
        return []
    y = _vals(stats, "ocl", "max_subgrade_force") - ocl
    out = []
    for mat in MATERIALS:
        for t in TEMPERATURES:
            name = case_name(mat, t)
            base = baseline.get(name, {}).get("max_subgrade_force", _NAN)
            if not math.isfinite(base):
                continue
            v, se, n = paired_relative(_vals(stats, name, "max_subgrade_force") - base, y)
            out.append(Comparison(f"{mat} {t:g} °C", -v, 0.25, 0.55, se, n))
    return out


# --------------------------------------------------------------------------- readings, errors, decomposition


def reading_statistics(rows: list[dict], cases: list[Case], realizations: int, reading: str) -> dict | None:
    """{case: {metric: CaseStat}} under one of :data:`READINGS`; None when no completed run
    provides it (the gravity readings need the track FMU's ``readings`` block; the
    irregularity share needs the smooth-track baselines)."""
    if reading == "irregularity_share":
        base = baseline_statistics(rows, cases)
        if not any(math.isfinite(v.get("max_subgrade_force", _NAN)) for v in base.values()):
            return None
        train = case_statistics(rows, cases, realizations)
        out = {}
        for c in cases:
            per = {}
            for m in METRICS:
                vals = np.asarray(train[c.name][m].values, float) - base[c.name][m]
                ok = vals[np.isfinite(vals)]
                per[m] = CaseStat(tuple(float(v) for v in vals), float(ok.mean()) if ok.size else _NAN,
                                  float(ok.std(ddof=1)) if ok.size > 1 else _NAN, int(ok.size))
            out[c.name] = per
        return out
    if reading != "train_induced" and not any(
            reading in (r.get("readings") or {}) for r in rows if is_completed(r["status"]) and _is_standard(r)):
        return None
    return case_statistics(rows, cases, realizations, reading)


def refined_values(rows: list[dict], reading: str = "train_induced") -> dict[str, dict[str, float]]:
    """{case: {metric: value}} of the completed refined runs under a gravity reading."""
    out = {}
    for r in rows:
        if r.get("variant") == "refined" and is_completed(r["status"]):
            out[r["case"]] = {m: row_value(r, m, reading) for m in METRICS}
    return out


def numerical_errors(stats: dict, refined: dict) -> dict[str, dict[str, dict]]:
    """Per case and metric: standard (realisation 0) and refined values, the numerical-error
    estimate num = |refined - standard| (absolute, SI, and relative to the standard value) and
    the Monte Carlo standard error of the mean se = std/sqrt(n) (absolute and relative to the
    mean; NaN for n < 2). {case: {metric: {standard, refined, num, num_rel, mean, se, se_rel, n}}}."""
    out = {}
    for case, per in stats.items():
        ref = refined.get(case) or {}
        row = {}
        for m, st in per.items():
            v0 = float(st.values[0]) if st.values else _NAN
            vr = _num(ref.get(m))
            num = abs(vr - v0)
            se = st.std / math.sqrt(st.n) if st.n > 1 and math.isfinite(st.std) else _NAN
            row[m] = {"standard": v0, "refined": vr, "num": num,
                      "num_rel": num / abs(v0) if v0 else _NAN, "mean": st.mean, "se": se,
                      "se_rel": se / abs(st.mean) if st.mean else _NAN, "n": st.n}
        out[case] = row
    return out


def decomposition(rows: list[dict], cases: list[Case], realizations: int) -> dict[str, dict[str, dict]]:
    """Per case, of the max subgrade force and each max deflection (SI): total (mean of the
    absolute reading, eqs. 7-9), self_weight (the self-weight share), quasi_static (the static
    wheel loads moved along the track), dynamic = total - self_weight - quasi_static, beam_weight
    (what the asphalt beam's own weight adds) and total_with_beam. NaN where the runs lack
    the blocks. {case: {metric: {...}}}."""
    absolute = case_statistics(rows, cases, realizations, "absolute")
    with_beam = case_statistics(rows, cases, realizations, "absolute_with_beam")
    out = {}
    for c in cases:
        mine = [r for r in rows if r["case"] == c.name and is_completed(r["status"]) and _is_standard(r)
                and r["realization"] is not None and r["realization"] >= 0]
        per = {}
        for m in DEFLECTION_FORCE:
            def share(name):
                vals = [_num((r.get(name) or {}).get(m)) for r in mine]
                vals = [v for v in vals if math.isfinite(v)]
                return float(np.mean(vals)) if vals else _NAN
            total = absolute[c.name][m].mean
            sw, qs = share("self_weight"), share("quasi_static")
            per[m] = {"total": total, "self_weight": sw, "quasi_static": qs, "dynamic": total - sw - qs,
                      "beam_weight": share("beam_weight"), "total_with_beam": with_beam[c.name][m].mean}
        out[c.name] = per
    return out


def self_weight_estimate(rows: list[dict], cases: list[Case]) -> dict[str, dict]:
    """Per case, the self-weight subgrade force per sleeper from the runs' own parameters [N]:
    g (M_s + M_b) for the asphalt tracks (beam weightless, eqs. 7-9), + g m_sb d with the beam's
    weight, g (M_s + M_b + M_oc) for the OCL; g from the vehicle FMU's ``gravity`` (9.81 m/s²
    if the runs do not record it). {case: {g, M_s, M_b, M_oc | m_sb, d, eqs_7_9, with_beam}}."""
    out = {}
    for c in cases:
        st = next((r["settings"] for r in rows if r["case"] == c.name and _is_standard(r) and r.get("settings")), None)
        if not st:
            continue
        g = _num(st.get("vehicle.gravity", 9.81))
        ms, mb = _num(st.get("track.M_s")), _num(st.get("track.M_b"))
        layer = int(st.get("track.layer", c.layer))
        if layer == 2:
            moc = _num(st.get("track.M_oc"))
            f = g * (ms + mb + moc)
            out[c.name] = {"g": g, "M_s": ms, "M_b": mb, "M_oc": moc, "eqs_7_9": f, "with_beam": f}
        else:
            msb, d = _num(st.get("track.m_sb")), _num(st.get("track.d"))
            f = g * (ms + mb)
            out[c.name] = {"g": g, "M_s": ms, "M_b": mb, "m_sb": msb, "d": d, "eqs_7_9": f,
                           "with_beam": f + g * msb * d}
    return out


def settings_by_run(rows: list[dict], variant: str = "standard") -> dict[str, dict]:
    """{run label: run_settings} of the completed runs of one variant that recorded their settings
    (what the statistics are from; a run that was stopped ran only part of its pass)."""
    return {run_label(r["case"], r["realization"] if r["realization"] is not None else 0, r.get("variant", "standard")):
            r["settings"] for r in rows if r.get("settings") and r.get("variant", "standard") == variant
            and is_completed(r.get("status"))}


def _key(v):
    return json.dumps(v, sort_keys=True, default=str)


def distinct_settings(per_run: dict[str, dict]) -> dict[str, list[dict]]:
    """{setting: [{"value": v, "runs": [label, ...]}, ...]} over the runs, one entry per
    distinct value (a setting a run lacks counts as the value None)."""
    keys = sorted({k for st in per_run.values() for k in st})
    out = {}
    for k in keys:
        groups: dict[str, dict] = {}
        for label, st in sorted(per_run.items()):
            v = st.get(k)
            groups.setdefault(_key(v), {"value": v, "runs": []})["runs"].append(label)
        out[k] = sorted(groups.values(), key=lambda g: g["runs"][0])
    return out


def evaluate_readings(rows: list[dict], cases: list[Case], realizations: int) -> dict[str, dict]:
    """{reading: {"available", "stats", "claims", "all_hold"}} for every reading of
    :data:`READINGS` (refined runs give the numerical errors of the gravity readings)."""
    out = {}
    for name in READINGS:
        st = reading_statistics(rows, cases, realizations, name)
        if st is None:
            out[name] = {"available": False, "stats": None, "claims": [], "all_hold": None}
            continue
        ref = refined_values(rows, name) if name in GRAVITY_READINGS else None
        claims = evaluate_claims(st, ref)
        hold = None if any(c.status == "N/A" for c in claims) else all(c.status == "PASS" for c in claims)
        out[name] = {"available": True, "stats": st, "claims": claims, "all_hold": hold}
    return out


# --------------------------------------------------------------------------- files


def summary_columns() -> list[str]:
    """summary.csv columns (units in brackets)."""
    cols = ["case", "material", "temperature [degC]", "layer", "n_completed", "n_failed"]
    for m, (_, unit, _) in METRICS.items():
        cols += [f"{m}_mean [{unit}]", f"{m}_std [{unit}]"]
    return cols


def write_summary_csv(path: Path, cases: list[Case], stats: dict, rows: list[dict]) -> Path:
    """One row per case: mean and sample std (ddof = 1) over the completed realisations
    (n_completed, n_failed count realisations; smooth-track baseline runs are not included)."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(summary_columns())
        for c in cases:
            n_fail = sum(1 for r in rows if r["case"] == c.name and not is_completed(r["status"]) and _is_standard(r)
                         and r["realization"] is not None and r["realization"] >= 0)
            line = [c.name, c.material or "OCL", "" if c.temperature_c is None else f"{c.temperature_c:g}",
                    c.layer, stats[c.name]["max_subgrade_force"].n, n_fail]
            for m, (_, _, f) in METRICS.items():
                s = stats[c.name][m]
                line += [f"{s.mean * f:.6g}", f"{s.std * f:.6g}"]
            w.writerow(line)
    return path


def write_runs_csv(path: Path, rows: list[dict]) -> Path:
    """Every run (SI units), sorted by case and realisation."""
    cols = ["case", "realization", "variant", "status", "wall_time [s]", "simulated_time [s]"]
    cols += [f"{m} [{'m' if 'deflection' in m else 'm/s2' if 'acceleration' in m else 'N'}]" for m in METRICS]
    cols += ["reason"]
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in sorted(rows, key=lambda r: (str(r["case"]), r["realization"] if r["realization"] is not None else -2,
                                             str(r.get("variant", "standard")))):
            w.writerow([r["case"], r["realization"], r.get("variant", "standard"), r["status"], f"{r['wall_time']:.3f}",
                        f"{r['simulated_time']:.6g}"] + [f"{r[m]:.8g}" for m in METRICS] + [r["reason"]])
    return path


# --------------------------------------------------------------------------- the study


@dataclass
class StudyResult:
    """What :func:`run_study` did: settings, cases, one row per run, statistics, claims, files.

    wall_time [s] of the whole study; workers: processes used; fmu_dir: folder the FMUs were
    copied from; fmus: {name: GUID} of the snapshot (what the runs used is in their summaries:
    :attr:`run_settings`); stats: {case: {metric: CaseStat}} over the realisations,
    train-induced; baseline: {case: {metric: value}} of the smooth-track runs (NaN without
    them); readings: :func:`evaluate_readings`; claims: the four ClaimResult under
    :attr:`claims_reading` (the paper's own quantity, :data:`HEADLINE_READING`, when the runs
    provide it, else train-induced); refined: {case: {metric: value}} of the refined runs
    (train-induced; empty when skipped).
    """

    out_dir: Path
    settings: StudySettings
    cases: list
    rows: list
    stats: dict
    claims: list
    baseline: dict
    wall_time: float
    workers: int
    fmu_dir: Path
    fmus: dict = field(default_factory=dict)
    paths: dict = field(default_factory=dict)
    readings: dict = field(default_factory=dict)
    claims_reading: str = "train_induced"
    refined: dict = field(default_factory=dict)
    status: str = "completed"   # 'completed' (every run), 'interrupted' (a signal), 'failed' (a run)
    reason: str = ""

    @property
    def complete(self) -> bool:
        return self.status == "completed"

    @property
    def failed_rows(self) -> list[dict]:
        return [r for r in self.rows if not is_completed(r["status"])]

    @property
    def standard_rows(self) -> list[dict]:
        return [r for r in self.rows if _is_standard(r)]

    @property
    def irregularity_share(self) -> list[Comparison]:
        """Claim (b) under the irregularity-share reading (see :func:`irregularity_share_reading`)."""
        return irregularity_share_reading(self.stats, self.baseline)

    @property
    def run_settings(self) -> dict[str, dict]:
        """{"standard": distinct_settings, "refined": distinct_settings} from the runs' summaries."""
        return {v: distinct_settings(settings_by_run(self.rows, v)) for v in ("standard", "refined")}

    @property
    def numerical_errors(self) -> dict:
        """:func:`numerical_errors` under the claims' reading (empty dicts without refined runs)."""
        st = self.readings.get(self.claims_reading, {}).get("stats") or self.stats
        return numerical_errors(st, refined_values(self.rows, self.claims_reading))

    @property
    def decomposition(self) -> dict:
        return decomposition(self.rows, self.cases, self.settings.realizations)

    @property
    def self_weight_estimate(self) -> dict:
        return self_weight_estimate(self.rows, self.cases)

    @property
    def mode(self) -> str:
        st = self.settings
        return ("quick" if st == study_settings(True) else "full" if st == study_settings(False)
                else "custom settings")

