"""Peak memory of the default run and of a run 10x longer (the same track at a tenth of the
speed, so 10x the simulated time and steps), each in a fresh process (ru_maxrss), with the
default recording interval; recording memory is bounded by the run length / output interval.

Usage: python bench/bench_memory.py
Prints a table and a final JSON line.
"""
from __future__ import annotations

import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, "bench")
from _common import default_scenario, ensure_fmus
from orchestrator.cosim.run import run
speed, interval = float(sys.argv[1]), float(sys.argv[2])
fmus = ensure_fmus()
t0 = time.perf_counter()
r = run(default_scenario(fmus, speed=speed, output_interval=interval))
print(json.dumps({"maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "simulated": r.summary["simulated_time"], "records": len(r.series),
                  "wall": time.perf_counter() - t0, "status": r.summary["status"]}))
"""


def measure(speed: float, interval: float) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, str(speed), str(interval)], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> dict:
    base = measure(25.0, 5e-4)
    long = measure(2.5, 5e-4)
    long_dec = measure(2.5, 5e-3)
    print(f"{'run':<34}{'simulated [s]':>14}{'records':>9}{'peak RSS [MB]':>15}{'wall [s]':>9}")
    for name, m in (("default (25 m/s, 5e-4 s records)", base), ("10x longer (2.5 m/s, 5e-4 s)", long),
                    ("10x longer, 5e-3 s records", long_dec)):
        print(f"{name:<34}{m['simulated']:>14.2f}{m['records']:>9}{m['maxrss_mb']:>15.1f}{m['wall']:>9.1f}")
    ratio = long["maxrss_mb"] / base["maxrss_mb"]
    print(f"peak memory ratio 10x longer / default: {ratio:.3f} (target <= 1.5)")
    out = {"bench": "memory", "default": base, "long": long, "long_decimated": long_dec, "ratio": ratio}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
