"""`railtrack export-ssp`: the SSP 1.0 package of track + vehicle + contact (orchestrator.interop.ssp).

Registered by ``orchestrator.cli`` through :func:`register_cli`. The heavy imports happen in
the handler, so ``railtrack --help`` stays fast.
"""
from __future__ import annotations

from pathlib import Path

#: the parameter sets of ``orchestrator.interop.ssp.standard_cases()`` (a test checks they agree)
CASE_NAMES = ("HMA-RFI_10C", "HMA-RFI_17C", "HMA-RFI_25C", "DAR1.5_10C", "DAR1.5_17C", "DAR1.5_25C", "OCL")
DEFAULT_OUT = Path("build/railtrack.ssp")


def _export(args) -> int:
    from orchestrator.cosim.build_all import build_all
    from orchestrator.cosim.scenario import Scenario, load_scenario
    from orchestrator.interop.ssp import export_ssp, read_experiment

    sc = load_scenario(Path(args.config)) if args.config else Scenario(plots=False)
    defaults = Scenario()
    default_paths = {defaults.track_fmu, defaults.vehicle_fmu}
    if any(not Path(p).exists() and p in default_paths for p in (sc.track_fmu, sc.vehicle_fmu)):
        print("building the FMUs into build/ ...")
        build_all(Path("build"))
    step = {} if args.step is None else {"step": args.step}
    out = export_ssp(Path(args.out), scenario=sc, case=args.case, stop_time=args.stop_time, **step)
    exp = read_experiment(out)
    print(f"wrote {out} (case {args.case}; parameter sets: {', '.join(CASE_NAMES)}; "
          f"DefaultExperiment {exp.start_time:g} .. {exp.stop_time:g} s, step {exp.step:g} s)")
    return 0


def register_cli(subparsers) -> None:
    """Add the ``export-ssp`` subcommand to the ``railtrack`` argument parser."""
    p = subparsers.add_parser(
        "export-ssp",
        help="write an SSP 1.0 package: track, vehicle and contact FMUs, one parameter set per case with the "
             "static start computed offline (for libcosim, OMSimulator and other SSP hosts)")
    p.add_argument("--case", default="HMA-RFI_17C",
                   help="parameter set bound in SystemStructure.ssd: " + ", ".join(CASE_NAMES) + " (default HMA-RFI_17C)")
    p.add_argument("--out", default=str(DEFAULT_OUT), help=f"output file (default {DEFAULT_OUT})")
    p.add_argument("--config", help="scenario TOML for vehicle, speed, irregularity, contact and FMU paths "
                                    "(default: the default scenario; its track parameters are overridden per case)")
    p.add_argument("--step", type=float, default=None,
                   help="communication step of the DefaultExperiment [s] (default: orchestrator.interop.ssp.DEFAULT_SSP_STEP, "
                        "5e-6; see docs/toolchains.md)")
    p.add_argument("--stop-time", type=float, help="stop time [s] (default: the end of the pass, as in `railtrack run`)")
    p.set_defaults(func=_export)
