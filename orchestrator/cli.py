"""`railtrack` command line: a thin layer over the Python API, every subcommand in one place.

build, track-static, run (the co-simulation master, orchestrator.cosim), materials
(orchestrator.asphalt), study and sweep (orchestrator.experiments), export-ssp
(orchestrator.interop). Handlers return an exit code: 0 done, 1 a run/case/claim run failed
(see each command), 2 bad input, 130 interrupted. The heavy imports happen in the handlers.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path

# only the standard library and the signal handling here: the handlers are installed before
# anything heavy is imported (a signal during an import is then only recorded)
from orchestrator.cosim.stop import STOP, Stopped, pause_here, stop_on_signals

#: the commands that stop at their next safe point on a signal and say so; the others (seconds of
#: work: build, track-static, materials, export-ssp, export-fmu, fmu-env) finish what they do first
REPORTS_STOPS = ("run", "study", "sweep", "design")
DEFAULT_SSP_OUT = Path("build/railtrack.ssp")


def _case_names() -> tuple[str, ...]:
    """The SSP parameter sets, one per case of the catalogue."""
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.experiments.cases import PAPER_CASES

    return tuple(tc.ssp_name for tc in PAPER_CASES)


def _version() -> str:
    """The installed package's version ('unknown' when run from a tree that is not installed)."""
    # deferred: this command's modules only (`railtrack --help` loads none)
    from importlib import metadata

    try:
        return metadata.version("railtrack-cosim")
    except metadata.PackageNotFoundError:
        return "unknown"


def _check_stop(what: str) -> None:
    """Raise :class:`Stopped` when a signal has arrived (``what``: 'before the run', ...)."""
    if STOP:
        raise Stopped(STOP, what)


# ------------------------------------------------------------------ build, track-static, run
def _fmu_folder(given: str | None) -> Path:
    """``--out``/``--fmu-dir`` of build and track-static: the given folder, else the project's."""
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.default_fmus import default_fmu_dir

    return Path(given) if given is not None else default_fmu_dir()


def _build(args) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.build_all import build_all

    for path in build_all(_fmu_folder(args.out), n_loads=args.loads, fmi_versions=args.fmi):
        print(f"wrote {path}")
    return 0


def _track_static(args) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.build_all import (
        build_all,
        stale_fmus,
    )
    from orchestrator.cosim.track_static import run_track_static

    folder = _fmu_folder(args.out)
    fmu = folder / "track.fmu"
    if args.rebuild or fmu in stale_fmus(folder):
        build_all(folder)
    for layer in (1, 2):
        print(run_track_static(fmu, load=args.load, layer=layer).format())
    return 0


def _run(args) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.build_all import ensure_default_fmus, train_track_fmu
    from orchestrator.cosim.default_fmus import resolve_fmu
    from orchestrator.cosim.fmu_pair import wheel_count
    from orchestrator.cosim.output_dir import ResultsFolder
    from orchestrator.cosim.results import run_is_complete
    from orchestrator.cosim.run import run
    from orchestrator.cosim.scenario import Scenario, load_scenario

    sc = load_scenario(Path(args.config)) if args.config is not None else Scenario()
    vehicle = None if args.vehicle is None else resolve_fmu(args.vehicle, None)
    if vehicle is not None and sc.train:
        raise ValueError(f"--vehicle replaces the one vehicle of a scenario, but {args.config} runs a train of "
                         f"{len(sc.train)} vehicles: name their FMUs in its [[vehicles]] entries")
    changes = {k: v for k, v in (("vehicle_fmu", vehicle), ("scheme", args.scheme), ("step", args.step),
                                 ("end_time", args.end_time)) if v is not None}
    if changes:
        sc = sc.with_(**changes)
    sc.check()
    ensure_default_fmus([sc.track_fmu, *(v.fmu for v in sc.vehicles)])
    if sc.train:   # one load point per wheel of the train
        sc = sc.with_(track_fmu=train_track_fmu(sc.track_fmu, sum(wheel_count(v.fmu) for v in sc.vehicles)))
        print(f"FMUs: track {sc.track_fmu}, vehicles " + ", ".join(v.fmu for v in sc.vehicles))
    else:
        print(f"FMUs: track {sc.track_fmu}, vehicle {sc.vehicle_fmu}")
    _check_stop("before the run")
    # checked and locked before the run; an incomplete pass never replaces a complete one
    with ResultsFolder(Path(args.out), overwrite=args.overwrite, is_complete=run_is_complete) as folder:
        result = run(sc, progress=not args.quiet)
        paths = result.write(folder.staging, plots=sc.plots or args.plots)
        out = folder.commit(complete=result.ok)
    s = result.summary
    print(f"status: {s['status']}{(' - ' + s['reason']) if s['reason'] else ''}")
    if args.vehicle and "fmus" in s:
        v = s["fmus"]["vehicle"]
        print(f"vehicle FMU {v['path']}: GUID {v['guid']}, SHA-256 {v['sha256']}")
    for w in s["warnings"]:
        print(f"warning: {w}")
    for n in s.get("notes", []):
        print(f"note: {n}")
    if "peak_contact_force" in s:
        n_w = len(s.get("peak_contact_force_per_wheel", []))
        print(f"peak contact force {s['peak_contact_force'] / 1e3:.2f} kN, minimum {s['min_contact_force'] / 1e3:.2f} kN, "
              f"dynamic amplification {s['dynamic_amplification']:.3f}" + (f" ({n_w} wheels)" if n_w > 4 else ""))
    if len(s.get("vehicles", [])) > 1:   # a train: one line per vehicle
        for v in s["vehicles"]:
            lost = sum(v["loss_of_contact_events"])
            print(f"  vehicle {v['vehicle']} ({Path(v['fmu']).name}, wheels {v['wheels'][0]}-{v['wheels'][-1]}): "
                  f"peak {v['peak_contact_force'] / 1e3:.2f} kN, minimum {v['min_contact_force'] / 1e3:.2f} kN, "
                  f"loss of contact {lost} time(s)")
    if "max_subgrade_force" in s:
        print(f"max subgrade force in the zone {s['max_subgrade_force'] / 1e3:.2f} kN; max displacement [mm]: "
              + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in s["max_displacement"].items()))
    if "max_subgrade_stress" in s:
        reading = s.get("gravity_reference", "equilibrium")
        reading = "absolute" if reading == "absolute" else "train-induced"
        print(f"max in the zone ({reading}): subgrade stress {s['max_subgrade_stress'] / 1e3:.1f} kPa, "
              f"sleeper-ballast pressure {s['max_sleeper_ballast_pressure'] / 1e3:.1f} kPa, "
              f"tensile strain at the bottom of the asphalt {s['max_subballast_strain'] * 1e6:.1f} microstrain")
    print(f"simulated {s['simulated_time']:.3f} s in {s['wall_time']:.1f} s wall ({s['scheme']}, step {s['step']:g} s)")
    print(f"results in {out}/: " + ", ".join(p.name for p in paths))
    return _exit_code("run", result.ok, s["status"] == "interrupted", out, Path(args.out))


def _exit_code(command: str, complete: bool, interrupted: bool, written: Path, out: Path) -> int:
    """The command's exit code, with its one stderr line when it did not simply complete:
    130/143/129 for a stop by SIGINT/SIGTERM/SIGHUP, 1 for a failure, 0 when complete (also
    when a signal came after the work had finished)."""
    kept = f"; {out} keeps the complete earlier result" if written != out else ""
    if complete:
        if STOP:
            print(f"{command}: {STOP.signal} came after the work had finished: the results in {written} are "
                  f"complete", file=sys.stderr)
        return 0
    if interrupted and STOP:
        print(f"{command}: {STOP.what}: the partial results are in {written}{kept}", file=sys.stderr)
        return STOP.exit_code
    print(f"{command}: incomplete: the results are in {written}{kept}", file=sys.stderr)
    return 1


def _positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text} is outside the accepted range (0, inf)")
    return value


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} is outside the accepted range 1, 2, ...")
    return value


# ------------------------------------------------------------------ materials
def _add_materials(subparsers) -> None:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.asphalt.layer_params import LOAD_FREQUENCY_HZ
    from orchestrator.asphalt.presets import preset_names

    p = subparsers.add_parser(
        "materials",
        help="asphalt sub-ballast materials: fit 4PB data, show modulus/damping/track parameters",
        description="Asphalt sub-ballast materials (see docs/materials.md).",
    )
    sub = p.add_subparsers(dest="materials_command", metavar="{fit,show}")
    sub.required = True

    pf = sub.add_parser("fit", help="fit master curve + shift + phase-angle model to a CSV")
    pf.add_argument("data", metavar="DATA.csv",
                    help="columns temperature_c, frequency_hz, modulus_mpa, "
                         "and phase_angle_deg or damping_ratio")
    pf.add_argument("--out", default="results/materials", metavar="DIR",
                    help="output folder for the plot and the fitted parameters (default: %(default)s)")
    pf.add_argument("--shift", choices=("arrhenius", "wlf"), default="arrhenius",
                    help="time-temperature shift model (default: %(default)s)")
    pf.add_argument("--t-ref", type=float, default=20.0, metavar="T",
                    help="reference temperature [degC] (default: %(default)s)")
    pf.set_defaults(func=_cmd_fit)

    ps = sub.add_parser("show", help="print modulus, damping and derived sub-ballast parameters")
    ps.add_argument("--material", default="HMA-RFI", metavar="NAME",
                    help=f"one of {', '.join(preset_names())} (default: %(default)s)")
    ps.add_argument("--temperature", type=float, action="append", metavar="T",
                    help="temperature [degC]; repeat for several (default: 10, 17, 25)")
    ps.add_argument("--frequency", type=_positive_float, default=LOAD_FREQUENCY_HZ, metavar="F",
                    help="load frequency [Hz] (default: %(default)s, the paper's section 6)")
    ps.set_defaults(func=_cmd_show)


def _cmd_fit(args: argparse.Namespace) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.asphalt.fit import fit_master_curve
    from orchestrator.asphalt.four_point_bending import read_4pb_csv
    from orchestrator.asphalt.plots import plot_fit

    try:
        data = read_4pb_csv(args.data)
        res = fit_master_curve(data, shift=args.shift, t_ref_c=args.t_ref)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(res.summary())
    out = Path(args.out)
    stem = Path(args.data).stem
    png = plot_fit(res, data, out / f"{stem}_fit.png")
    js = out / f"{stem}_fit.json"
    js.write_text(json.dumps({
        "source": str(args.data),
        "shift": res.shift.kind,
        "t_ref_c": res.shift.t_ref_c,
        "params": res.params,
        "std_errors": {k: (v if math.isfinite(v) else None) for k, v in res.std_errors.items()},
        "rms_log10_modulus": res.rms_log10_modulus,
        "rms_damping": res.rms_damping,
        "damping_quantity": res.damping_quantity,
        "units": {"delta": "log10 MPa", "alpha": "log10 MPa", "activation_energy": "J/mol",
                  "c2": "K", "phi_max": "rad", "log10_fr_peak": "log10 Hz", "width": "decades"},
    }, indent=2) + "\n", encoding="utf-8")
    print(f"plot: {png}\nparameters: {js}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.asphalt.layer_params import (
        TrackGeometry,
        subballast_parameters,
    )
    from orchestrator.asphalt.presets import get_preset
    from orchestrator.experiments.cases import TEMPERATURES

    temps = args.temperature if args.temperature else list(TEMPERATURES)
    try:
        mat = get_preset(args.material)
        geo = TrackGeometry()
        rows = [(t, subballast_parameters(mat, t, args.frequency, geo)) for t in temps]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{mat.name}: density {mat.density:g} kg/m^3, binder {mat.binder_pct:g} %, "
          f"rubber {mat.rubber_pct:g} %, air voids {mat.air_voids_pct:g} %")
    print(f"  {mat.notes}")
    print(f"  geometry: h = {geo.subballast_thickness:g} m, b_eff = {geo.effective_beam_width:.3f} m, "
          f"load frequency {args.frequency:g} Hz")
    hdr = (f"{'T [degC]':>9s} {'|E*| [MPa]':>11s} {'phi [deg]':>9s} {'eta [-]':>8s} "
           f"{'m_sb [kg/m]':>11s} {'EI_sb [N m2]':>12s} {'xi_sb [-]':>9s} {'K_sb [N/m]':>11s} "
           f"{'C_sb [N s/m]':>12s}")
    print(hdr)
    for t, p in rows:
        phi = math.degrees(math.atan(p.loss_factor))
        print(f"{t:9.1f} {p.modulus / 1e6:11.0f} {phi:9.2f} {p.loss_factor:8.4f} {p.m_sb:11.1f} "
              f"{p.EI_sb:12.4g} {p.xi_sb:9.4f} {p.K_sb:11.4g} {p.C_sb:12.4g}")
    return 0


# ------------------------------------------------------------------ study
def _add_study(subparsers) -> None:
    p = subparsers.add_parser(
        "study",
        help="the paper's study: HMA-RFI/DAR1.5 at 10/17/25 °C and OCL, claims table, report",
        description="Run the seven track cases over R irregularity realisations on local processes, "
                    "write summary.csv, figures and report.md, and print the claims table (docs/study.md).",
    )
    p.add_argument("--quick", action="store_true",
                   help="one realisation, no smooth-track baseline (7 runs, < 3 min on 2 cores)")
    p.add_argument("--realizations", type=_positive_int, metavar="R",
                   help="number of irregularity realisations (default: 1 with --quick, else 5)")
    p.add_argument("--workers", type=_positive_int, metavar="N", help="worker processes (default: os.cpu_count())")
    p.add_argument("--out", default="results/study", metavar="DIR",
                   help="output folder (default: %(default)s; --sensitivity writes into DIR/sensitivity)")
    p.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="existing folder with track.fmu and vehicle_aln668.fmu, built there if missing or older "
                        "than the sources (default: the project's FMU folder, $RAILTRACK_FMU_DIR or the "
                        "user cache; see `railtrack build --help`)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--train", default=None, metavar="FILE",
                   help="a scenario TOML whose [[vehicles]] (the project's vehicle FMUs by name) make the train every "
                        "case runs, and whose track n_sleepers and zone fractions the study takes (e.g. "
                        "examples/train_aln668_x3.toml)")
    p.add_argument("--sensitivity", action="store_true",
                   help="Morris screening of the claims over the uncertain inputs (docs/sensitivity.md); "
                        "written into DIR/sensitivity of --out DIR")
    p.add_argument("--trajectories", type=int, metavar="R",
                   help="with --sensitivity: Morris trajectories, 2..1000 (default 10, 4 with --quick)")
    p.add_argument("--factors", metavar="A,B,...",
                   help="with --sensitivity: the inputs varied (default: all; names in docs/sensitivity.md)")
    _add_security_options(p)
    p.set_defaults(func=_cmd_study)


def _floats(text: str) -> tuple[float, ...]:
    """argparse type: comma-separated numbers."""
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None


def _add_design(subparsers) -> None:
    p = subparsers.add_parser(
        "design",
        help="a trackbed section against the AREMA limits, its damage and life per layer, and a thickness sweep",
        description="Run the section at each season temperature, check the sleeper-ballast and subgrade pressures "
                    "against AREMA, compute the damage and service life of the asphalt and the subgrade "
                    "(KENTRACK transfer functions), and sweep the asphalt thickness (docs/design.md).")
    p.add_argument("--quick", action="store_true", help="sweep 8, 12, 16, 20 cm (13 runs; well under 5 min on 2 cores)")
    p.add_argument("--material", default="HMA-RFI", help="HMA-RFI (default), DAR1.5 or OCL")
    p.add_argument("--thickness", type=float, default=0.12, metavar="M", help="asphalt thickness [m] (default 0.12)")
    p.add_argument("--temperatures", type=_floats, default=(10.0, 17.0, 25.0), metavar="T1,T2,...",
                   help="season temperatures of the asphalt [degC] (default 10,17,25)")
    p.add_argument("--season-weights", type=_floats, default=None, metavar="W1,W2,...",
                   help="each season's share of the traffic, summing to 1 (default: equal)")
    p.add_argument("--subgrade-modulus", type=float, default=20.0, metavar="MPA",
                   help="subgrade modulus [MPa] (default 20, the paper's); K_g and C_g follow it")
    p.add_argument("--trains-per-day", type=float, default=None, metavar="N",
                   help="passes of the vehicle per day (default 60, an assumption)")
    p.add_argument("--mgt", type=float, default=None, metavar="MGT",
                   help="traffic in million gross (short) tons per year, with --train-mass")
    p.add_argument("--train-mass", type=float, default=None, metavar="KG", help="gross mass of one train [kg]")
    p.add_argument("--thicknesses", type=_floats, default=None, metavar="H1,H2,...",
                   help="the sweep's asphalt thicknesses [m] (default 0.08 to 0.20 by 0.02; --quick: 0.08,0.12,0.16,0.20)")
    p.add_argument("--workers", type=_positive_int, metavar="N", help="worker processes (default: os.cpu_count())")
    p.add_argument("--out", default="results/design", metavar="DIR", help="output folder (default: %(default)s)")
    p.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="existing folder with track.fmu and vehicle_aln668.fmu (default: the project's FMU folder)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_design)


def _cmd_design(args: argparse.Namespace) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.experiments.design_run import run_design
    from orchestrator.experiments.design_settings import FULL_THICKNESSES_M, QUICK_THICKNESSES_M, DesignSettings

    try:
        traffic = {"mgt_per_year": args.mgt, "train_mass_kg": args.train_mass,
                   "trains_per_day": None if (args.mgt is not None or args.train_mass is not None)
                   else (60.0 if args.trains_per_day is None else args.trains_per_day)}
        if args.trains_per_day is not None and traffic["trains_per_day"] is None:
            raise ValueError("give either --trains-per-day or --mgt with --train-mass, not both")
        st = DesignSettings(material=args.material, thickness_m=args.thickness, temperatures_c=args.temperatures,
                            season_weights=args.season_weights, subgrade_modulus_mpa=args.subgrade_modulus,
                            thicknesses_m=args.thicknesses or (QUICK_THICKNESSES_M if args.quick else FULL_THICKNESSES_M),
                            quick=args.quick, **traffic)
        fmu_dir = _study_fmu_dir(args.fmu_dir)
        _check_stop("before the design")
        res = run_design(Path(args.out), st, workers=args.workers, progress=not args.quiet, fmu_dir=fmu_dir)
    except ValueError as exc:
        print(f"error: the design could not run: {exc}", file=sys.stderr)
        return 2
    sec = res.section
    if sec is not None and sec.life is not None:
        print(f"design: {res.status}: service life {sec.life.life_years:.4g} years, governed by the {sec.life.governing}")
        for c in sec.checks():
            print(f"  {c['limit'].label}: {c['value'] / 1e3:.2f} kPa (limit {c['limit'].value_pa / 1e3:.1f} kPa): "
                  f"{'pass' if c['passes'] else 'FAIL'}")
    print(f"report: {res.out_dir / 'design.md'}")
    return _exit_code("design", res.complete, res.status == "interrupted", res.out_dir, Path(args.out))


def _study_train_settings(path: str, quick: bool):
    """The study's settings for a train: the [[vehicles]] of the scenario file ``path`` (the
    project's vehicle FMUs) and its track's n_sleepers and zone fractions."""
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.scenario import TrainVehicle, load_scenario
    from orchestrator.experiments.study_settings import TRAIN_FMUS, study_settings

    sc = load_scenario(Path(path))
    if not sc.train:
        raise ValueError(f"--train {path} has no [[vehicles]] entries: give a scenario file with a train")
    train = []
    for i, v in enumerate(sc.train):
        name = Path(v.fmu).name
        if name not in TRAIN_FMUS:
            raise ValueError(f"--train {path}: vehicles[{i + 1}].fmu = {v.fmu}: the study runs the project's vehicle "
                             f"FMUs ({', '.join(n[:-4] for n in TRAIN_FMUS)})")
        train.append(TrainVehicle(name, dict(v.parameters), v.offset))
    tp = sc.track_parameters
    zone = {k: float(tp[k]) for k in ("zone_start_fraction", "zone_end_fraction") if k in tp}
    return dataclasses.replace(study_settings(quick), train=tuple(train), n_sleepers=int(tp["n_sleepers"]), **zone)


def _cmd_study(args: argparse.Namespace) -> int:
    args.fmu_dir = _study_fmu_dir(args.fmu_dir)
    if (args.workers or os.cpu_count() or 1) > 1:  # the workers' fork server imports while this process does
        # deferred: this command's modules only (`railtrack --help` loads none)
        from orchestrator.experiments.parallel import start_worker_server

        start_worker_server()
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.results import is_completed
    from orchestrator.experiments.study_run import run_study
    from orchestrator.experiments.study_text import claims_text

    if args.sensitivity or args.trajectories is not None or args.factors is not None:
        # deferred: this command's modules only (`railtrack --help` loads none)
        from orchestrator.experiments.sensitivity.command import cmd_sensitivity

        return cmd_sensitivity(args, _security_from_args)

    try:
        security = _security_from_args(args)
        settings = _study_train_settings(args.train, args.quick) if args.train is not None else None
        _check_stop("before the study")
        res = run_study(Path(args.out), quick=args.quick, realizations=args.realizations, workers=args.workers,
                        progress=not args.quiet, fmu_dir=Path(args.fmu_dir), security=security, settings=settings)
    except ValueError as exc:   # an OSError goes to main(): 1 when the machine failed (disk full), else 2
        print(f"error: the study could not run: {exc}", file=sys.stderr)
        return 2
    print(claims_text(res.claims, res.claims_reading))
    counts = {}
    for r in res.rows:
        key = "completed" if is_completed(r["status"]) else r["status"]
        counts[key] = counts.get(key, 0) + 1
    others = "; ".join(f"{n} {k}" for k, n in counts.items() if k != "completed")
    print(f"study: {res.status}: {counts.get('completed', 0)}/{len(res.rows)} runs completed in {res.wall_time:.1f} s "
          f"on {res.workers} worker(s)" + (f"; {others} (see the report, section 'Runs')" if others else ""))
    print(f"report: {res.paths['report.md']}")
    return _exit_code("study", res.complete, res.status == "interrupted", res.out_dir, Path(args.out))


# ------------------------------------------------------------------ export-ssp
def _add_export_ssp(subparsers) -> None:
    case_names = _case_names()
    p = subparsers.add_parser(
        "export-ssp",
        help="write an SSP 1.0 package: track, vehicle and contact FMUs, one parameter set per case with the "
             "static start computed offline (for libcosim, OMSimulator and other SSP hosts)")
    p.add_argument("--case", default="HMA-RFI_17C",
                   help="parameter set bound in SystemStructure.ssd: " + ", ".join(case_names) + " (default HMA-RFI_17C)")
    p.add_argument("--out", default=str(DEFAULT_SSP_OUT), help=f"output file (default {DEFAULT_SSP_OUT})")
    p.add_argument("--config", help="scenario TOML for vehicle, speed, irregularity, contact and FMU paths "
                                    "(default: the default scenario; its track parameters are overridden per case)")
    p.add_argument("--step", type=_positive_float, default=None,
                   help="communication step of the DefaultExperiment [s] (default: orchestrator.interop.ssp.DEFAULT_SSP_STEP, "
                        "5e-6; see docs/toolchains.md)")
    p.add_argument("--stop-time", type=_positive_float, help="stop time [s] (default: the end of the pass, as in `railtrack run`)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version of the project's FMUs in the package (default 2; 3: their FMI 3.0 versions, "
                        "built when missing; an FMU of one's own stays as it is)")
    p.set_defaults(func=_export_ssp)


def _export_ssp(args) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.build_all import ensure_default_fmus, fmi3_versions, train_track_fmu
    from orchestrator.cosim.fmu_pair import wheel_count
    from orchestrator.cosim.scenario import Scenario, load_scenario
    from orchestrator.interop.ssp import export_ssp, read_experiment

    sc = load_scenario(Path(args.config)) if args.config else Scenario(plots=False)
    ensure_default_fmus([sc.track_fmu, *(v.fmu for v in sc.vehicles)])
    if sc.train:   # one load point per wheel of the train: one vehicle component per vehicle
        sc = sc.with_(track_fmu=train_track_fmu(sc.track_fmu, sum(wheel_count(v.fmu) for v in sc.vehicles)))
    if args.fmi == 3:
        if sc.train:
            print("railtrack export-ssp: --fmi 3 exports one vehicle: a train's track FMU (track_<n>loads.fmu) "
                  "has no FMI 3.0 build", file=sys.stderr)
            return 2
        v3 = fmi3_versions([sc.track_fmu, sc.vehicle_fmu])
        sc = sc.with_(track_fmu=v3[sc.track_fmu], vehicle_fmu=v3[sc.vehicle_fmu])
    step = {} if args.step is None else {"step": args.step}
    out = export_ssp(Path(args.out), scenario=sc, case=args.case, stop_time=args.stop_time, fmi_version=args.fmi, **step)
    exp = read_experiment(out)
    print(f"wrote {out} (case {args.case}; FMI {args.fmi}.0 FMUs; parameter sets: {', '.join(_case_names())}; "
          f"DefaultExperiment {exp.start_time:g} .. {exp.stop_time:g} s, step {exp.step:g} s)")
    return 0


# ------------------------------------------------------------------ export-fmu
def _add_export_fmu(subparsers) -> None:
    case_names = _case_names()
    p = subparsers.add_parser(
        "export-fmu",
        help="write one FMU of the coupled system for a case: an FMU Manipulation Toolbox container of the track, "
             "vehicle and contact FMUs with the case's parameters and static start as start values (for Simulink, "
             "Dymola, fmusim and other hosts that take one FMU)")
    p.add_argument("--case", default="HMA-RFI_17C", choices=case_names, metavar="CASE",
                   help="the case: " + ", ".join(case_names) + " (default HMA-RFI_17C)")
    p.add_argument("--out", help="output file (default build/railtrack_<case>.fmu, '-' and '.' in the case as '_')")
    p.add_argument("--config", help="scenario TOML for vehicle, speed, irregularity, contact and FMU paths "
                                    "(default: the default scenario; its track parameters are overridden by the case)")
    p.add_argument("--step", type=_positive_float, default=None,
                   help="the container's internal communication step [s] (default 5e-6, as export-ssp; see "
                        "docs/toolchains.md)")
    p.add_argument("--stop-time", type=_positive_float,
                   help="stop time of the DefaultExperiment [s] (default: the end of the pass)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version of the container's interface (default 2; the embedded FMUs are FMI 2.0)")
    p.set_defaults(func=_export_fmu)


def _export_fmu(args) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.build_all import ensure_default_fmus, train_track_fmu
    from orchestrator.cosim.fmu_pair import wheel_count
    from orchestrator.cosim.scenario import Scenario, load_scenario
    from orchestrator.interop.fmu_container import ContainerToolMissing, default_experiment, export_fmu

    sc = load_scenario(Path(args.config)) if args.config else Scenario(plots=False)
    ensure_default_fmus([sc.track_fmu, *(v.fmu for v in sc.vehicles)])
    if sc.train:   # one load point per wheel of the train
        sc = sc.with_(track_fmu=train_track_fmu(sc.track_fmu, sum(wheel_count(v.fmu) for v in sc.vehicles)))
    step = {} if args.step is None else {"step": args.step}
    try:
        out = export_fmu(None if args.out is None else Path(args.out), scenario=sc, case=args.case,
                         stop_time=args.stop_time, fmi_version=args.fmi, **step)
    except ContainerToolMissing as exc:
        print(f"railtrack export-fmu: {exc}", file=sys.stderr)
        return 2
    exp = default_experiment(out)
    print(f"wrote {out} (case {args.case}; FMI {args.fmi}.0 container; DefaultExperiment {exp[0]:g} .. {exp[1]:g} s, "
          f"internal step {exp[2]:g} s)")
    return 0


# ------------------------------------------------------------------ sweep
def _add_sweep(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="run a parametric / Monte Carlo sweep on Dask (resumable)",
                              description="Run every case of a sweep file (docs/sweeps.md) on a Dask cluster; "
                                          "a rerun skips completed cases.")
    p.add_argument("file", help="sweep TOML file (see examples/sweep_*.toml)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, tls://host:port with the --tls-* "
                                       "options (default: a local cluster on 127.0.0.1)")
    p.add_argument("--workers", type=_positive_int, help="local worker processes (default: one per core); with "
                                                "--scheduler: wait for this many workers")
    p.add_argument("--out", help="output folder (default results/sweep/<name>, the sweep file's name or file name)")
    p.add_argument("--strict", action="store_true", help="run nothing if any case is invalid")
    p.add_argument("--force", action="store_true", help="rerun completed cases too")
    p.add_argument("--dry-run", action="store_true", help="list and check the cases, run nothing")
    p.add_argument("--no-plots", action="store_true", help="skip the [plots] of the sweep file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_security_options(p)
    p.set_defaults(func=_sweep)


def _sweep(args) -> int:
    if args.scheduler is None and not args.dry_run:
        # deferred: this command's modules only (`railtrack --help` loads none)
        from orchestrator.experiments.parallel import start_worker_server

        start_worker_server()
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.build_all import ensure_default_fmus
    from orchestrator.cosim.results import is_completed
    from orchestrator.experiments.parallel import plain_tcp_warning
    from orchestrator.experiments.sweep import load_sweep, plan_sweep, referenced_fmus, run_sweep

    spec = load_sweep(Path(args.file))
    out = Path(args.out) if args.out else Path("results") / "sweep" / spec.name
    try:
        security = _security_from_args(args)
        _check_sweep_out(out, given=args.out is not None)
        if args.scheduler is not None and not args.dry_run:
            # deferred: this command's modules only (`railtrack --help` loads none)
            from orchestrator.experiments.dask_address import check_scheduler

            check_scheduler(args.scheduler, security)   # a short probe instead of Dask's 60 s timeout
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    warning = None if security is not None else plain_tcp_warning(args.scheduler)
    if warning and not args.dry_run:
        print(warning, file=sys.stderr)
    ensure_default_fmus(referenced_fmus(spec))
    if args.dry_run:
        plan = plan_sweep(spec)
        for c in plan.cases:
            state = f"INVALID: {c.error}" if c.error else "ok"
            print(f"{c.case_id}  " + ", ".join(f"{k}={'-' if v is None else v}" for k, v in c.settings.items())
                  + f"  {state}")
        print(f"{len(plan.cases)} cases, {len(plan.invalid)} invalid; results would go to {out}/")
        return 1 if plan.invalid else 0
    _check_stop("before the sweep")
    res = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers, security=security,
                    progress=not args.quiet,
                    strict=args.strict, force=args.force, plots=not args.no_plots)
    n = len(res.rows) + len(res.pending)
    done = sum(is_completed(r["status"]) for r in res.rows)
    stopped = sum(r["status"] == "interrupted" for r in res.rows)
    print(f"{done}/{n} cases completed ({len(res.skipped)} before, {len(res.ran)} run now), "
          f"{len(res.failed)} failed, " + (f"{stopped} interrupted, " if stopped else "")
          + f"{len(res.pending)} not run; {res.wall_time:.1f} s wall")
    for r in res.rows:
        if not is_completed(r["status"]):
            print(f"  {r['status']} {r['case_id']}: {r['reason']}  (see {out}/cases/{r['case_id']}/)")
    print(f"results in {out}/: summary.csv, cases/<case_id>/" + (", plots/" if res.plots else ""))
    if res.interrupted:
        what = STOP.what if STOP else "interrupted"
        print(f"sweep: {what}: completed cases are kept, the plots were not redrawn; rerun the same command "
              f"to resume", file=sys.stderr)
        return STOP.exit_code if STOP else 130
    if STOP and res.complete:
        print(f"sweep: {STOP.signal} came after the last case had finished: the sweep is complete", file=sys.stderr)
    return 0 if res.complete else 1


# ------------------------------------------------------------------ fmu-env
# The Python an FMU starts in a host that is not Python: this interpreter's settings (what a
# build records in each FMU's resources/railtrack_python.txt) and those each FMU recorded.
def _add_fmu_env(sub) -> None:
    p = sub.add_parser("fmu-env", help="the Python the FMUs start in hosts that are not Python (and how to change it)")
    p.add_argument("fmus", nargs="*", help="FMU files whose recorded Python to show")
    p.set_defaults(func=_fmu_env)


def _fmu_env(args) -> int:
    # deferred: this command's modules only (`railtrack --help` loads none)
    import zipfile

    # deferred: this command's modules only (`railtrack --help` loads none)
    from fmu_common.python_env import settings_text
    from fmu_common.slave import PYTHON_FILE

    print("# this Python (what a build here records):")
    sys.stdout.write(settings_text())
    for fmu in args.fmus:
        with zipfile.ZipFile(fmu) as z:
            try:
                text = z.read(f"resources/{PYTHON_FILE}").decode("utf-8")
            except KeyError:
                raise ValueError(f"{fmu}: no resources/{PYTHON_FILE} (built before the FMUs recorded their Python)") from None
        print(f"# recorded in {fmu}:")
        sys.stdout.write(text)
    print("# In a host that is not Python the FMU uses, in order: RAILTRACK_PYTHON (a python3 of the same")
    print("# version, with a shared libpython, numpy and scipy), the recorded Python, python3 on PATH. To use")
    print("# this Python on this machine (e.g. FMUs built elsewhere):")
    print(f"export RAILTRACK_PYTHON={sys.executable}")
    return 0


def _check_sweep_out(out: Path, given: bool) -> None:
    """ValueError when the sweep's output folder is an existing file."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{'--out ' if given else 'the output folder '}{out} is a file, not a folder: "
                         "choose a folder (a new one, or one of an earlier run of this sweep)")


def _study_fmu_dir(given: str | None) -> Path:
    """The study's FMU folder: the project's FMU folder (built there when missing or stale)
    unless --fmu-dir names one, which must exist (FMUs missing in it are built there)."""
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.cosim.default_fmus import default_fmu_dir

    if given is None:
        return default_fmu_dir()
    path = Path(given)
    if not path.exists():
        raise ValueError(f"--fmu-dir {path} does not exist: give a folder that holds (or is to hold) track.fmu "
                         f"and vehicle_aln668.fmu, or leave the option out to use {default_fmu_dir()}")
    if not path.is_dir():
        raise ValueError(f"--fmu-dir {path} is a file, not a folder")
    return path


# ------------------------------------------------------------------ securing Dask (sweep, study)
# --tls-ca-file/--tls-cert/--tls-key build a mutual-TLS Security; without them Dask's own
# configuration applies (distributed.comm.tls.* in a Dask config file, or the
# DASK_DISTRIBUTED__COMM__TLS__* environment variables); docs/sweeps.md shows a secured cluster.
def _add_security_options(p: argparse.ArgumentParser) -> None:
    """Add the TLS options to a subcommand's parser."""
    g = p.add_argument_group("securing the Dask connections (mutual TLS; see docs/sweeps.md)")
    g.add_argument("--tls-ca-file", metavar="PEM", help="CA certificate that signed the cluster's certificates")
    g.add_argument("--tls-cert", metavar="PEM", help="this client's certificate (also used by an embedded cluster)")
    g.add_argument("--tls-key", metavar="PEM", help="its private key (default: inside --tls-cert)")


def _security_from_args(args: argparse.Namespace):
    """The Security of the options (None when none is given). ValueError naming a missing
    option; FileNotFoundError naming a missing file."""
    # deferred: this command's modules only (`railtrack --help` loads none)
    from orchestrator.experiments.parallel import tls_security

    ca, cert, key = args.tls_ca_file, args.tls_cert, args.tls_key
    if ca is None and cert is None and key is None:
        return None
    if ca is None or cert is None:
        raise ValueError("--tls-ca-file and --tls-cert go together (and --tls-key unless the key is in the cert file)")
    return tls_security(ca, cert, key)


# ------------------------------------------------------------------ the parser
def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="railtrack", description="Train-track co-simulation with FMUs")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    b = sub.add_parser("build", help="build the FMUs (into the project's FMU folder, or --out DIR)")
    b.add_argument("--loads", type=_positive_int, default=4, help="number of load points of the track FMU (default 4)")
    b.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: the project's FMU folder, which scenarios use: $RAILTRACK_FMU_DIR, "
                        "else the user cache, ~/.cache/railtrack-cosim/fmus on Linux)")
    b.add_argument("--fmi", type=int, nargs="+", choices=(2, 3), default=[2], metavar="VERSION",
                   help="FMI versions to build: 2 (default: track.fmu, ...; every run, study and export uses these), "
                        "3 (track_fmi3.fmu, ...: FMI 3.0 co-simulation of the same slaves), or both: --fmi 2 3")
    b.set_defaults(func=_build)

    t = sub.add_parser("track-static", help="build the FMUs and run the track FMU under a static load")
    t.add_argument("--load", type=_positive_float, default=100e3, help="load [N] (default 100 kN)")
    t.add_argument("--out", default=None, metavar="DIR", help="FMU folder (default: the project's FMU folder)")
    t.add_argument("--rebuild", action="store_true", help="rebuild the FMUs first")
    t.set_defaults(func=_track_static)

    r = sub.add_parser("run", help="co-simulate a vehicle crossing the track (defaults: the paper's scenario)")
    r.add_argument("--config", help="scenario TOML file (see examples/ and orchestrator/cosim/scenario.py)")
    r.add_argument("--out", default="results/run", help="output folder (default results/run)")
    r.add_argument("--vehicle", help="vehicle FMU to use instead of the scenario's")
    r.add_argument("--scheme", help="coupling scheme: auto (default: feedthrough when both FMUs offer it, else implicit), feedthrough, implicit, extrapolated, jacobi")
    r.add_argument("--step", type=_positive_float, help="communication step [s], > 0")
    r.add_argument("--end-time", type=_positive_float, help="end time [s], > 0")
    r.add_argument("--overwrite", action="store_true",
                   help="replace an --out folder that already holds results (whole: no stale files stay)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--plots", action="store_true",
                   help="also write contact_forces.png, probe_deflections.png, envelopes.png (about 1 s more)")
    r.set_defaults(func=_run)

    _add_materials(sub)
    _add_study(sub)
    _add_design(sub)
    _add_export_ssp(sub)
    _add_export_fmu(sub)
    _add_sweep(sub)
    _add_fmu_env(sub)
    return parser


def _starts_a_local_cluster(argv: list[str]) -> bool:
    """True when ``argv`` looks like a `study`/`sweep` on the embedded cluster: its workers' fork
    server is then started before the parser's imports (a guess; the handlers decide and start it
    anyway; a server started for nothing only imports in the background)."""
    if not argv or argv[0] not in ("study", "sweep", "design"):
        return False
    if set(argv[1:]) & {"-h", "--help", "--dry-run"} or any(a.startswith("--scheduler") for a in argv[1:]):
        return False
    workers = [b for a, b in zip(argv, argv[1:], strict=False) if a == "--workers"]
    workers += [a.split("=", 1)[1] for a in argv[1:] if a.startswith("--workers=")]
    n = int(workers[-1]) if workers and workers[-1].isdigit() else (os.cpu_count() or 1)
    return n > 1


def main(argv: list[str] | None = None) -> int:
    with stop_on_signals():  # first: from here on a signal is a request, read at the next safe point
        pause_here("start")
        argv = sys.argv[1:] if argv is None else list(argv)
        if _starts_a_local_cluster(argv):
            # deferred: this command's modules only (`railtrack --help` loads none)
            from orchestrator.experiments.parallel import start_worker_server

            start_worker_server()
        args = make_parser().parse_args(argv)
        try:
            _check_stop("before the command started")
            code = int(args.func(args) or 0)
            if STOP and args.command not in REPORTS_STOPS:  # seconds of work, finished whole
                print(f"railtrack {args.command}: {STOP.signal} came while it ran: it finished first",
                      file=sys.stderr)
            return code
        except Stopped as exc:
            print(f"railtrack {args.command}: {exc}", file=sys.stderr)
            return exc.exit_code
        except KeyboardInterrupt:  # raised by code, not by a signal
            print(f"railtrack {args.command}: interrupted", file=sys.stderr)
            return 130
        except OSError as exc:  # 1: the environment failed (disk full, I/O, read-only), 2: a path
            # deferred: this command's modules only (`railtrack --help` loads none)
            from orchestrator.cli_errors import os_error_line

            text, code = os_error_line(exc, getattr(args, "out", None))
            print(f"railtrack: error: {text}", file=sys.stderr)
            return code
        except Exception as exc:
            # deferred: this command's modules only (`railtrack --help` loads none)
            from fmpy.fmi1 import FMICallException

            if not isinstance(exc, (ValueError, FileNotFoundError, FMICallException)):
                raise
            print(f"railtrack: error: {exc}", file=sys.stderr)
            return 2


if __name__ == "__main__":
    sys.exit(main())
