"""`railtrack sweep sweep.toml [--scheduler ADDRESS] [--tls-ca-file F --tls-cert F --tls-key F] [--workers N] [--out DIR]` (docs/sweeps.md).

Registered by ``orchestrator.cli`` through :func:`register_cli`; also runnable on its own as
``python -m orchestrator.sweep_cli sweep sweep.toml ...``. Exit codes: 0 every case completed,
1 some case failed, 2 bad input (nothing run), 130 interrupted (rerun to resume).
"""
from __future__ import annotations

import sys
from pathlib import Path


def _sweep(args) -> int:
    from orchestrator.cosim.build_all import build_all, stale_fmus
    from orchestrator.experiments.sweep import load_sweep, plan_sweep, referenced_fmus, run_sweep

    from orchestrator.dask_cli import security_from_args
    from orchestrator.experiments.parallel import plain_tcp_warning

    spec = load_sweep(Path(args.file))
    try:
        security = security_from_args(args)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    warning = None if security is not None else plain_tcp_warning(args.scheduler)
    if warning and not args.dry_run:
        print(warning, file=sys.stderr)
    build = Path("build").resolve()
    if any(p.parent == build for p in referenced_fmus(spec)) and stale_fmus(build):
        print("building the FMUs into build/ (missing or older than the installed sources) ...")
        build_all(build)
    out = Path(args.out) if args.out else Path("results") / "sweep" / spec.name
    if args.dry_run:
        plan = plan_sweep(spec)
        for c in plan.cases:
            state = f"INVALID: {c.error}" if c.error else "ok"
            print(f"{c.case_id}  " + ", ".join(f"{k}={'-' if v is None else v}" for k, v in c.settings.items())
                  + f"  {state}")
        print(f"{len(plan.cases)} cases, {len(plan.invalid)} invalid; results would go to {out}/")
        return 1 if plan.invalid else 0
    res = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers, security=security, progress=not args.quiet,
                    strict=args.strict, force=args.force, plots=not args.no_plots)
    n = len(res.rows) + len(res.pending)
    done = sum(r["status"] == "completed" for r in res.rows)
    print(f"{done}/{n} cases completed ({len(res.skipped)} before, {len(res.ran)} run now), "
          f"{len(res.failed)} failed, {len(res.pending)} not run; {res.wall_time:.1f} s wall")
    for r in res.rows:
        if r["status"] != "completed":
            print(f"  failed {r['case_id']}: {r['reason']}  (see {out}/cases/{r['case_id']}/error.txt)")
    print(f"results in {out}/: summary.csv, cases/<case_id>/" + (", plots/" if res.plots else ""))
    if res.interrupted:
        print("interrupted: completed cases are kept; rerun the same command to resume", file=sys.stderr)
        return 130
    return 0 if res.complete else 1


def register_cli(subparsers) -> None:
    """Add the ``sweep`` command to the ``railtrack`` parser's subparsers."""
    p = subparsers.add_parser("sweep", help="run a parametric / Monte Carlo sweep on Dask (resumable)",
                              description="Run every case of a sweep file (docs/sweeps.md) on a Dask cluster; "
                                          "a rerun skips completed cases.")
    p.add_argument("file", help="sweep TOML file (see examples/sweep_*.toml)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, tls://host:port with the --tls-* "
                                       "options (default: a local cluster on 127.0.0.1)")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core); with "
                                                "--scheduler: wait for this many workers")
    p.add_argument("--out", help="output folder (default results/sweep/<name>, the sweep file's name or file name)")
    p.add_argument("--strict", action="store_true", help="run nothing if any case is invalid")
    p.add_argument("--force", action="store_true", help="rerun completed cases too")
    p.add_argument("--dry-run", action="store_true", help="list and check the cases, run nothing")
    p.add_argument("--no-plots", action="store_true", help="skip the [plots] of the sweep file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    from orchestrator.dask_cli import add_security_options

    add_security_options(p)
    p.set_defaults(func=_sweep)


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m orchestrator.sweep_cli sweep``): the railtrack CLI."""
    from orchestrator.cli import main as railtrack_main

    return railtrack_main(argv)


if __name__ == "__main__":
    sys.exit(main())
