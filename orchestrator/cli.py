"""`railtrack` command line: a thin layer over the Python API."""
from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

DEFAULT_BUILD = Path("build")


def _build(args) -> int:
    from orchestrator.cosim.build_all import build_all

    for path in build_all(Path(args.out), n_loads=args.loads):
        print(f"wrote {path}")
    return 0


def _track_static(args) -> int:
    from orchestrator.cosim.build_all import build_all, stale_fmus
    from orchestrator.track_static import run_track_static

    fmu = Path(args.out) / "track.fmu"
    if args.rebuild or fmu in stale_fmus(Path(args.out)):
        build_all(Path(args.out))
    for layer in (1, 2):
        print(run_track_static(fmu, load=args.load, layer=layer).format())
    return 0


def _run(args) -> int:
    from orchestrator.cosim.build_all import build_all, stale_fmus
    from orchestrator.cosim.run import run
    from orchestrator.cosim.scenario import Scenario, load_scenario

    sc = load_scenario(Path(args.config)) if args.config else Scenario()
    changes = {}
    if args.vehicle:
        changes["vehicle_fmu"] = args.vehicle
    if args.scheme:
        changes["scheme"] = args.scheme
    if args.step:
        changes["step"] = args.step
    if args.end_time:
        changes["end_time"] = args.end_time
    if changes:
        sc = sc.with_(**changes)
    sc.check()
    defaults = Scenario()
    default_paths = {defaults.track_fmu, defaults.vehicle_fmu}
    if {sc.track_fmu, sc.vehicle_fmu} & default_paths and stale_fmus(Path("build")):
        print("building the FMUs into build/ (missing or older than the installed sources) ...")
        build_all(Path("build"))
    result = run(sc, progress=not args.quiet)
    paths = result.write(Path(args.out), plots=sc.plots)
    s = result.summary
    print(f"status: {s['status']}{(' - ' + s['reason']) if s['reason'] else ''}")
    if "peak_contact_force" in s:
        print(f"peak contact force {s['peak_contact_force'] / 1e3:.2f} kN, minimum {s['min_contact_force'] / 1e3:.2f} kN, "
              f"dynamic amplification {s['dynamic_amplification']:.3f}")
    if "max_subgrade_force" in s:
        print(f"max subgrade force in the zone {s['max_subgrade_force'] / 1e3:.2f} kN; max displacement [mm]: "
              + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in s["max_displacement"].items()))
    print(f"simulated {s['simulated_time']:.3f} s in {s['wall_time']:.1f} s wall ({s['scheme']}, step {s['step']:g} s)")
    print(f"results in {Path(args.out)}/: " + ", ".join(p.name for p in paths))
    return 0 if result.ok else 1


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="railtrack", description="Train-track co-simulation with FMUs")
    sub = parser.add_subparsers(dest="command", required=True)

    b = sub.add_parser("build", help="build the FMUs into build/")
    b.add_argument("--loads", type=int, default=4, help="number of load points of the track FMU (default 4)")
    b.add_argument("--out", default=str(DEFAULT_BUILD), help="output folder (default build/)")
    b.set_defaults(func=_build)

    t = sub.add_parser("track-static", help="build the FMUs and run the track FMU under a static load")
    t.add_argument("--load", type=float, default=100e3, help="load [N] (default 100 kN)")
    t.add_argument("--out", default=str(DEFAULT_BUILD), help="FMU folder (default build/)")
    t.add_argument("--rebuild", action="store_true", help="rebuild the FMUs first")
    t.set_defaults(func=_track_static)

    r = sub.add_parser("run", help="co-simulate a vehicle crossing the track (defaults: the paper's scenario)")
    r.add_argument("--config", help="scenario TOML file (see examples/ and orchestrator/cosim/scenario.py)")
    r.add_argument("--out", default="results/run", help="output folder (default results/run)")
    r.add_argument("--vehicle", help="vehicle FMU to use instead of the scenario's")
    r.add_argument("--scheme", help="coupling scheme: jacobi, extrapolated, implicit")
    r.add_argument("--step", type=float, help="communication step [s]")
    r.add_argument("--end-time", type=float, help="end time [s]")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_run)

    for module in ("orchestrator.materials_cli", "orchestrator.study_cli", "orchestrator.ssp_cli",
                   "orchestrator.sweep_cli", "orchestrator.fmu_env_cli"):
        importlib.import_module(module).register_cli(sub)  # a broken subcommand module is an error
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"railtrack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
