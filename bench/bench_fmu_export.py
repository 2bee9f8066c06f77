"""The single-FMU export (`railtrack export-fmu`) in fmusim: cost and agreement with `railtrack run`.

- ``export``: wall time of ``export_fmu`` (the case's SSP, the container build) for FMI 2.0.
- ``fmusim``: fmusim (``--fmusim``, or the test suite's build/fmusim) runs the container from a
  plain environment over ``--segment`` seconds of the pass without the irregularity's fade-in
  (the wheels see it from t = 0), recording every internal step: wall time, and per 1000
  internal steps.
- ``agreement``: the container's peak and minimum contact force against ``railtrack run``'s
  default coupling at the same step over the same segment (relative differences); the
  one-step delay of the container's Jacobi exchange sets them (docs/toolchains.md).

Usage: python bench/bench_fmu_export.py [--segment 0.02] [--step 5e-6] [--fmusim PATH]
Prints a table and a final JSON line.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import BUILD, Timer, ensure_fmus, single_threaded_blas

from orchestrator.cosim.run import run
from orchestrator.cosim.scenario import IrregularityConfig, Scenario
from orchestrator.interop.fmu_container import export_fmu
from orchestrator.interop.ssp import case_scenario, compute_static_start, standard_cases

CASE = "HMA-RFI_17C"
PLAIN = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/")}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--segment", type=float, default=0.02)
    ap.add_argument("--step", type=float, default=5e-6)
    ap.add_argument("--fmusim", default=os.environ.get("RAILTRACK_FMUSIM", str(BUILD / "fmusim" / "build" / "fmusim" / "fmusim")))
    args = ap.parse_args(argv)
    fmus = ensure_fmus()
    sc = Scenario(track_fmu=str(fmus / "track.fmu"), vehicle_fmu=str(fmus / "vehicle_aln668.fmu"), plots=False,
                  irregularity=IrregularityConfig(ramp=0.0))
    with tempfile.TemporaryDirectory() as d:
        with Timer() as t_export:
            fmu = export_fmu(Path(d) / "railtrack.fmu", scenario=sc, case=CASE, step=args.step, stop_time=args.segment)
        out = Path(d) / "out.csv"
        t0 = time.perf_counter()
        proc = subprocess.run([args.fmusim, "--interface-type", "cs", "--stop-time", repr(args.segment),
                               "--output-interval", repr(args.step), "--output-file", str(out), str(fmu)],
                              env=PLAIN, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"fmusim failed ({proc.returncode}): {proc.stdout[-1000:]}{proc.stderr[-1000:]}")
        with open(out, newline="") as f:
            rows = list(csv.reader(f))
    cols = [i for i, n in enumerate(rows[0]) if n.startswith("contact.contact[") and n.endswith("].force")]
    F = np.array([[float(r[i]) for i in cols] for r in rows[1:]])
    t_end = float(rows[-1][0])
    steps = len(rows) - 1
    case = next(c for c in standard_cases() if c.name == CASE)
    with single_threaded_blas():
        s = run(case_scenario(sc, case).with_(step=args.step, end_time=t_end, output_interval=args.step)).summary
    peak = (F.max() - s["peak_contact_force"]) / s["peak_contact_force"]
    low = (F.min() - s["min_contact_force"]) / s["min_contact_force"]
    print(f"load average {os.getloadavg()[0]:.2f}; case {CASE}, internal step {args.step:g} s, segment 0 .. {t_end:g} s")
    print(f"export_fmu (FMI 2.0): {t_export.s:.2f} s")
    whole = compute_static_start(case_scenario(sc, case)).end_time   # the pass, as export_fmu's DefaultExperiment
    print(f"fmusim, plain environment: {wall:.2f} s for {steps} internal steps = {wall / steps * 1e6:.0f} ms "
          f"per 1000 steps; the whole pass (0 .. {whole:g} s) would take about {wall / steps * whole / args.step / 60:.0f} "
          f"min at this step")
    print(f"against railtrack run at the same step: peak force {peak:+.1e}, minimum force {low:+.2%}")
    res = {"bench": "fmu_export", "export_s": t_export.s, "fmusim_s": wall, "steps": steps,
           "ms_per_1000_steps": wall / steps * 1e6, "whole_pass_min": wall / steps * whole / args.step / 60,
           "peak_rel": peak, "min_rel": low}
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
