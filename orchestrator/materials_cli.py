"""``railtrack materials`` subcommand: fit four-point-bending data, show material properties.

Wire into the main CLI with ``register_cli(subparsers)``; the handler is stored as
``args.func`` and returns an exit code (0 ok, 2 bad input).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from orchestrator.asphalt.layer_params import TrackGeometry, subballast_parameters
from orchestrator.asphalt.materials import (
    fit_master_curve,
    get_preset,
    plot_fit,
    preset_names,
    read_4pb_csv,
)

__all__ = ["register_cli", "main"]


def register_cli(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``materials`` subcommand (``fit`` and ``show``) to an argparse subparsers object."""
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
    ps.add_argument("--frequency", type=float, default=2.0, metavar="F",
                    help="load frequency [Hz] (default: %(default)s, the paper's section 6)")
    ps.set_defaults(func=_cmd_show)
    return p


def _cmd_fit(args: argparse.Namespace) -> int:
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
    temps = args.temperature if args.temperature else [10.0, 17.0, 25.0]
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


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m orchestrator.materials_cli materials show``): the railtrack CLI."""
    from orchestrator.cli import main as railtrack_main

    return railtrack_main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
