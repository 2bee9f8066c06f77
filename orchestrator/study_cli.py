"""``railtrack study``: run the paper's study (seven cases x R realisations) and judge its claims.

Wire into the main CLI with ``register_cli(subparsers)``; the handler is stored as
``args.func`` and returns an exit code: 0 when the study ran (failed claims are findings, not
errors; failed runs are recorded in the report), 1 when no run completed, 2 for bad input.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["register_cli", "main"]


def register_cli(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``study`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "study",
        help="the paper's study: HMA-RFI/DAR1.5 at 10/17/25 °C and OCL, claims table, report",
        description="Run the seven track cases over R irregularity realisations on local processes, "
                    "write summary.csv, figures and report.md, and print the claims table (docs/study.md).",
    )
    p.add_argument("--quick", action="store_true",
                   help="one realisation, no smooth-track baseline (7 runs, < 3 min on 2 cores)")
    p.add_argument("--realizations", type=int, metavar="R",
                   help="number of irregularity realisations (default: 1 with --quick, else 5)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: os.cpu_count())")
    p.add_argument("--out", default="results/study", metavar="DIR", help="output folder (default: %(default)s)")
    p.add_argument("--fmu-dir", default="build", metavar="DIR",
                   help="folder with track.fmu and vehicle_aln668.fmu, built there if missing (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    from orchestrator.dask_cli import add_security_options

    add_security_options(p)
    p.set_defaults(func=_cmd_study)
    return p


def _cmd_study(args: argparse.Namespace) -> int:
    from orchestrator.experiments.study_report import claims_text
    from orchestrator.experiments.study_run import run_study

    if args.realizations is not None and args.realizations < 1:
        print(f"error: --realizations must be >= 1, got {args.realizations}", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print(f"error: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    from orchestrator.dask_cli import security_from_args

    try:
        security = security_from_args(args)
        res = run_study(Path(args.out), quick=args.quick, realizations=args.realizations, workers=args.workers,
                        progress=not args.quiet, fmu_dir=Path(args.fmu_dir), security=security)
    except (ValueError, OSError) as exc:
        print(f"error: the study could not run: {exc}", file=sys.stderr)
        return 2
    print(claims_text(res.claims, res.claims_reading))
    n_bad = len(res.failed_rows)
    print(f"{len(res.rows) - n_bad}/{len(res.rows)} runs completed in {res.wall_time:.1f} s on {res.workers} "
          f"worker(s)" + (f"; {n_bad} failed (see the report, section 'Runs')" if n_bad else ""))
    print(f"report: {res.paths['report.md']}")
    return 0 if n_bad < len(res.rows) else 1


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m orchestrator.study_cli study --quick``): the railtrack CLI."""
    from orchestrator.cli import main as railtrack_main

    return railtrack_main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
