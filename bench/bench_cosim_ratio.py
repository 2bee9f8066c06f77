"""Co-simulation vs monolithic solve of the default pass at the default step, and the cost per
communication step against the track length (a 1 km track included).

- ``ratio``: wall time of ``run(default scenario)`` (the default coupling at 2e-3 s) over
  that of the monolithic fixed-step solve of the same pass at the same step with the same
  track kernel (``solve_fixed_step(..., track_solver="alias")``, the track FMU's alias-class step). At this
  step both solve the same discrete equations (bench/bench_equal_accuracy.py: equal error),
  so this is the ratio at equal accuracy. Medians of ``--repeat``; the headline values of
  both are printed (their relative difference).
- ``length``: co-simulation on tracks of
  ``--lengths`` sleepers (default 160, 640, 1540 = 1 km at d = 0.65 m; K = K~ = 4N), run for
  ``--end-time`` (default 0.3 s): set-up (FMU loading and checks), start (initialisation: static
  solve, factorisations, constant outputs; the run's wall time minus its step loop) and the wall
  time per communication step (the summary's ``stepping_wall_time`` over its
  ``communication_steps``), with the growth exponent of the per-step cost.

Usage: python bench/bench_cosim_ratio.py [--repeat 3] [--lengths 160 640 1540] [--end-time 0.3] [--scheme NAME]
Prints a table and a final JSON line.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics

from _common import single_threaded_blas, Timer, default_scenario, ensure_fmus

from orchestrator.cosim.run import run
from orchestrator.reference.from_scenario import headline, reference_problem, relative_errors
from orchestrator.reference.monolithic import solve_fixed_step


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--lengths", type=int, nargs="*", default=[160, 640, 1540])
    ap.add_argument("--end-time", type=float, default=0.3)
    ap.add_argument("--scheme", default=None, help="coupling scheme of the co-simulation (default: the scenario's, auto)")
    args = ap.parse_args(argv)
    fmus = ensure_fmus()
    sc = default_scenario(fmus)
    if args.scheme is not None:
        sc = sc.with_(scheme=args.scheme)
    h = sc.comm_step
    prob, plan, probe, zone = reference_problem(sc)
    co, mono = [], []
    for _ in range(args.repeat):
        with Timer() as t:
            r = run(sc)
        co.append(t.s)
        with Timer() as t:
            m = solve_fixed_step(prob, h, plan.end_time, record_every=10**9, probe=probe, zone=zone,
                                 track_solver="alias")
        mono.append(t.s)
    err = relative_errors(headline(r.summary), headline(m))
    ratio = statistics.median(co) / statistics.median(mono)
    print(f"load average {os.getloadavg()[0]:.2f}; step {h:g} s; medians of {args.repeat}")
    print(f"co-simulation {statistics.median(co):.2f} s, monolithic {statistics.median(mono):.2f} s: "
          f"ratio {ratio:.2f}; headline differences {', '.join(f'{k} {v:.1e}' for k, v in err.items())}")
    rows = []
    print(f"{'N':>6}{'length [m]':>12}{'set-up [s]':>12}{'start [s]':>11}{'per step [ms]':>15}")
    for N in args.lengths:
        s2 = sc.with_(track_parameters={"n_sleepers": N}, end_time=args.end_time)
        with Timer() as t:
            r = run(s2)
        setup = t.s - r.summary["wall_time"]
        per = r.summary["stepping_wall_time"] / r.summary["communication_steps"]   # the step loop alone
        start = r.summary["wall_time"] - r.summary["stepping_wall_time"]
        length = N * 0.65
        rows.append({"N": N, "length": length, "setup": setup, "start": start, "per_step": per,
                     "status": r.summary["status"]})
        print(f"{N:>6}{length:>12.0f}{setup:>12.2f}{start:>11.2f}{per * 1e3:>15.3f}")
    if len(rows) >= 2:
        a, b = rows[0], rows[-1]
        expo = math.log(b["per_step"] / a["per_step"]) / math.log(b["N"] / a["N"])
        print(f"growth exponent of the cost per communication step, N = {a['N']} to {b['N']}: {expo:.2f}")
    out = {"bench": "cosim_ratio", "co": co, "mono": mono, "ratio": ratio, "errors": err, "lengths": rows}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    with single_threaded_blas():
        main()
