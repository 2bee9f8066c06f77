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
- ``floor``: the feedthrough step's FMI calls alone (``CoupledFmus.step_held`` and
  ``set_end_forces``: two doSteps, four gets, three sets, with their channel sizes for the
  four wheels) on two instances of a trivial pythonfmu FMU (fmu_common/railtrack_echo.py)
  through the same master classes (fmu_io.FmuSlave), as many steps as the default pass: the
  cost of the calls with no physics and no glue. ``(monolithic + floor) / monolithic`` is the
  lowest ratio a co-simulation with pythonfmu FMUs could reach at this step; the run's own
  FMI calls per step are checked against the nine replayed.
- ``table``: the best a compiled value table in the proxy could do (the slave fills it at
  doStep and reads the inputs set there, so that only doStep enters Python): the floor minus
  the replay of the calls that would still enter Python (:func:`python_calls`), taken off the
  co-simulation's time.

With ``--cars N``: the same for a train of N ALn 668 in multiple unit on a 300-sleeper track
(the track FMU with 4N load points; the floor replays every vehicle FMU's own calls).

Usage: python bench/bench_cosim_ratio.py [--repeat 3] [--lengths 160 640 1540] [--end-time 0.3] [--scheme NAME] [--cars N]
Prints a table and a final JSON line.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import tempfile
from pathlib import Path

import numpy as np
from _common import Timer, default_scenario, ensure_fmus, single_threaded_blas

import fmu_common
from fmu_common.build import build_fmu, package_dir
from fmu_common.railtrack_echo import RailtrackEcho
from orchestrator.cosim.fmu_io import FmuSlave
from orchestrator.cosim.fmu_pair import TRACK_PROBES
from orchestrator.cosim.run import run
from orchestrator.cosim.scenario import TrainVehicle
from orchestrator.reference.from_scenario import headline, reference_problem, relative_errors
from orchestrator.reference.monolithic import solve_fixed_step


def feedthrough_calls(n: int, cars: tuple[int, ...] | None = None) -> tuple:
    """The feedthrough step's FMI calls (CoupledFmus.step_held, set_end_forces) for n wheels:
    (FMU, call, values read or set): the vehicle's wheel outputs and compliances, then its wheel
    outputs; the track's load-point displacements and compliances, then its displacements,
    velocities and probes. ``cars``: a train's wheels per vehicle (default one vehicle of n):
    every vehicle FMU makes its own calls ("vehicle1", ...)."""
    cars = tuple(cars) if cars else (n,)
    names = ["vehicle"] if len(cars) == 1 else [f"vehicle{i + 1}" for i in range(len(cars))]
    probes = len(TRACK_PROBES)
    v = list(zip(names, cars, strict=True))
    return tuple([(name, "do_step", 0) for name, _ in v] + [("track", "do_step", 0)]
                 + [(name, "get", 3 * c + c * c) for name, c in v]
                 + [("track", "set", n), ("track", "get", n + n * n)]
                 + [(name, "set", c) for name, c in v] + [("track", "set", n)]
                 + [(name, "get", 3 * c) for name, c in v] + [("track", "get", 2 * n + probes)])


def python_calls(calls: tuple) -> tuple:
    """The calls of :func:`feedthrough_calls` that would still enter the FMU's Python if the
    compiled proxy kept a value table that the slave fills at doStep: the doSteps and every get
    after a set to the same FMU in the step (the outputs follow the inputs just set: the
    feedthrough). The sets and the gets right after doStep would be served in C at no cost (an
    optimistic bound: the table's own copies are not counted)."""
    out, was_set = [], set()
    for role, call, k in calls:
        if call == "set":
            was_set.add(role)
        elif call == "do_step" or role in was_set:
            out.append((role, call, k))
    return tuple(out)


def fmi_floor(calls: tuple, steps: int, h: float, repeat: int) -> float:
    """Wall time [s] of ``steps`` communication steps of ``calls`` (:func:`feedthrough_calls`)
    on two instances of the echo FMU (the minimum of ``repeat``)."""
    n = max(k for _, _, k in calls)
    with tempfile.TemporaryDirectory() as d:
        fmu = build_fmu(package_dir(fmu_common) / "railtrack_echo.py", Path(d) / "echo.fmu",
                        [package_dir(fmu_common)], RailtrackEcho.variable_specs({"n": n}), {"n": n})
        slaves = {role: FmuSlave(fmu, role) for role in dict.fromkeys(r for r, _, _ in calls)}
        for s in slaves.values():
            s.fmu.setupExperiment(startTime=0.0)
            s.fmu.enterInitializationMode()
            s.fmu.exitInitializationMode()
        plan = []
        for role, call, k in calls:
            s = slaves[role]
            ch = None if call == "do_step" else s.channel([f"{'u' if call == 'set' else 'y'}[{j}]"
                                                            for j in range(1, k + 1)])
            plan.append((call, getattr(s, call), ch, None if call != "set" else np.arange(float(k))))
        best, t = math.inf, 0.0
        for _ in range(repeat):
            with Timer() as tm:
                for _ in range(steps):
                    for call, fn, ch, vals in plan:
                        if call == "do_step":
                            fn(t, h)
                        elif call == "set":
                            fn(ch, vals)
                        else:
                            fn(ch)
                    t += h
            best = min(best, tm.s)
        for s in slaves.values():
            s.close()
    return best


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--lengths", type=int, nargs="*", default=[160, 640, 1540])
    ap.add_argument("--end-time", type=float, default=0.3)
    ap.add_argument("--scheme", default=None, help="coupling scheme of the co-simulation (default: the scenario's, auto)")
    ap.add_argument("--cars", type=int, default=1,
                    help="a train of this many ALn 668 in multiple unit (23.54 m apart) on a 300-sleeper track")
    args = ap.parse_args(argv)
    fmus = ensure_fmus()
    sc = default_scenario(fmus)
    tmp = tempfile.TemporaryDirectory()
    if args.cars > 1:   # the track FMU with one load point per wheel, a track that holds the train
        from fmu_track.build import build_track_fmu

        track = build_track_fmu(Path(tmp.name) / f"track_{4 * args.cars}loads.fmu", n_loads=4 * args.cars)
        sc = sc.with_(track_fmu=str(track), train=tuple(TrainVehicle(sc.vehicle_fmu, {}, 23.54 * i)
                                                        for i in range(args.cars)),
                      track_parameters={"n_sleepers": 300, "zone_start_fraction": 0.4, "zone_end_fraction": 0.6})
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
    steps = int(r.summary["communication_steps"])
    per_step_calls = float(r.summary["fmi_calls"].get("per_step", math.nan))
    calls = feedthrough_calls(len(r.summary["static_forces"]), tuple(len(v["wheels"]) for v in r.summary["vehicles"]))
    if args.scheme in (None, "auto", "feedthrough") and round(per_step_calls) != len(calls):
        raise SystemExit(f"the run made {per_step_calls:g} FMI calls per step; the floor replays "
                         f"{len(calls)} (update feedthrough_calls)")
    floor = fmi_floor(calls, steps, h, args.repeat)
    kept = python_calls(calls)
    saved = max(0.0, floor - fmi_floor(kept, steps, h, args.repeat))
    mono_s = statistics.median(mono)
    table_ratio = (statistics.median(co) - saved) / mono_s
    print(f"load average {os.getloadavg()[0]:.2f}; step {h:g} s; medians of {args.repeat}")
    print(f"co-simulation {statistics.median(co):.2f} s, monolithic {mono_s:.2f} s: "
          f"ratio {ratio:.2f}; headline differences {', '.join(f'{k} {v:.1e}' for k, v in err.items())}")
    print(f"floor: the {len(calls)} FMI calls per step alone, on trivial pythonfmu FMUs, {steps} steps: "
          f"{floor:.3f} s ({floor / steps * 1e6:.0f} us per step); (monolithic + floor) / monolithic = "
          f"{(mono_s + floor) / mono_s:.2f}; the co-simulation's cost beyond the monolithic and the floor: "
          f"{(statistics.median(co) - mono_s - floor) / steps * 1e6:.0f} us per step")
    print(f"a C-side value table: {len(calls) - len(kept)} of the {len(calls)} calls served in C, "
          f"{len(kept)} still enter Python (the doSteps, the gets after a set); at most "
          f"{saved / steps * 1e6:.0f} us per step saved: ratio at best {table_ratio:.2f}")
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
    out = {"bench": "cosim_ratio", "co": co, "mono": mono, "ratio": ratio, "errors": err, "lengths": rows,
           "floor": floor, "floor_ratio": (mono_s + floor) / mono_s,
           "table_saving": saved, "table_ratio": table_ratio, "python_calls": len(kept), "steps": steps, "fmi_calls_per_step": per_step_calls}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    with single_threaded_blas():
        main()
