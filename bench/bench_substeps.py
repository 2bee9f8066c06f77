"""Feedthrough vs implicit coupling when the track FMU takes internal substeps.

A sprung vehicle (2 wheels) over a 2 mm V-shaped dip that lifts a wheel off the rail, N = 60,
communication step 2e-4 s, both FMUs at max_internal_step = 1e-4 s (two internal steps per
communication step). With substeps the track FMU re-runs its pending step for every end force
it is read at and its compliance costs one re-run per load point, so the feedthrough scheme is
exact but slower here; ``scheme = "auto"`` therefore keeps ``implicit`` (the same case is
tests/test_feedthrough.py's loss-of-contact test). Medians of ``--repeat``.

Usage: python bench/bench_substeps.py [--repeat 3]
Prints a table and a final JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
from pathlib import Path

from _common import Timer, ensure_fmus, single_threaded_blas

from orchestrator.cosim.run import run
from orchestrator.cosim.scenario import IrregularityConfig, Scenario


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    fmus = ensure_fmus()
    h = 2e-4
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "dip.csv"
        csv.write_text("x,z\n0,0\n20,0\n20.1,0.002\n20.2,0\n39,0\n")
        sc = Scenario(track_fmu=str(fmus / "track.fmu"), vehicle_fmu=str(fmus / "vehicle_sprung.fmu"),
                      track_parameters={"n_sleepers": 60, "max_internal_step": h / 2},
                      vehicle_parameters={"max_internal_step": h / 2}, x0=18.0, end_time=0.12, step=h,
                      irregularity=IrregularityConfig(kind="csv", csv=str(csv), ramp=0.0))
        rows = {}
        for name in ("implicit", "feedthrough"):
            walls, r = [], None
            for _ in range(args.repeat):
                with Timer() as t:
                    r = run(sc.with_(scheme=name))
                walls.append(t.s)
            s = r.summary
            rows[name] = {"wall": statistics.median(walls), "peak": s["peak_contact_force"],
                          "fmu_steps_per_step": s["coupling_stats"]["fmu_steps"] / s["coupling_stats"]["steps"],
                          "loss_of_contact_time": s["loss_of_contact_time"]}
    print(f"load average {os.getloadavg()[0]:.2f}; step {h:g} s, two internal steps; medians of {args.repeat}")
    for name, row in rows.items():
        print(f"{name:<12} wall {row['wall']:6.2f} s  step pairs/step {row['fmu_steps_per_step']:.2f}  "
              f"peak {row['peak']:.2f} N  loss of contact {row['loss_of_contact_time']} s")
    out = {"bench": "substeps", "rows": rows}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    with single_threaded_blas():
        main()
