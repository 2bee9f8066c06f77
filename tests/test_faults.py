"""Faults a hostile but fair user meets, through the command line in subprocesses: signals,
kill -9, reruns into the same folder, concurrent writers, unwritable outputs, typed bad
values, an FMU without state support, stale FMUs, silent non-convergence. Short scenarios
(N = 60 sleepers) keep it fast."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmu_common.build import build_fmu, package_dir

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]


def _scenario(tmp_path: Path, fmu_dir: Path, extra: str = "", vehicle: str | None = None, name="sc.toml") -> Path:
    path = tmp_path / name
    path.write_text(f"""end_time = 0.2
[track]
fmu = "{fmu_dir / 'track.fmu'}"
[track.parameters]
n_sleepers = 60
[vehicle]
fmu = "{vehicle or fmu_dir / 'vehicle_aln668.fmu'}"
[irregularity]
kind = "none"
[output]
plots = false
{extra}
""", encoding="utf-8")
    return path


def _railtrack(*args, timeout=240, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, **kw)


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


# --------------------------------------------------------------------------- signals
@pytest.mark.parametrize("sig, rc, words", [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
def test_a_signal_stops_the_run_at_a_step_boundary_and_writes_the_partial_results(fmu_dir, tmp_path, sig, rc, words):
    sc = _scenario(tmp_path, fmu_dir)
    out = tmp_path / "run"
    # a small step makes the pass long (minutes): the signal lands while it steps
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", "--config", sc, "--out", out,
                             "--step", "2e-5", "--quiet"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    staging = tmp_path / f".run.partial-{proc.pid}"
    t0 = time.time()
    while not staging.exists() and time.time() - t0 < 60:
        time.sleep(0.1)
    time.sleep(3.0)  # the FMUs load and start stepping
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == rc, (stdout, stderr)
    s = _summary(out)
    assert s["status"] == "interrupted" and words in s["reason"] and s["stop_signal"] == words
    assert 0 < s["simulated_time"] < 0.5
    assert "Traceback" not in stderr and "fatal" not in s["reason"]
    assert (out / "series.csv").stat().st_size > 0
    assert not staging.exists()


# --------------------------------------------------------------------------- the results folder
def test_results_are_whole_or_absent_reruns_need_overwrite_and_a_kill_leaves_the_old_run(fmu_dir, tmp_path):
    sc = _scenario(tmp_path, fmu_dir)
    out = tmp_path / "run"
    first = _railtrack("run", "--config", sc, "--out", out, "--quiet")
    assert first.returncode == 0, first.stderr
    before = _summary(out)
    # a rerun into a folder with results is refused before anything runs
    again = _railtrack("run", "--config", sc, "--out", out, "--quiet")
    assert again.returncode == 2 and "already holds results" in again.stderr and "--overwrite" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    # kill -9 mid-run with --overwrite: the old run stays whole, nothing half-written beside it
    (out / "stale.png").write_bytes(b"x")
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", "--config", sc, "--out", out,
                             "--overwrite", "--step", "2e-5", "--quiet"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(4.0)
    proc.kill()
    proc.wait(timeout=60)
    assert _summary(out) == before and (out / "stale.png").exists()
    assert (tmp_path / f".run.partial-{proc.pid}").exists()  # the dead run's staging folder
    # --overwrite replaces the folder whole (no stale file stays) and clears the dead staging folder
    third = _railtrack("run", "--config", sc, "--out", out, "--overwrite", "--quiet", "--end-time", "0.05")
    assert third.returncode == 0, third.stderr
    assert not (out / "stale.png").exists() and _summary(out)["scenario"]["end_time"] == 0.05
    assert not list(tmp_path.glob(".run.partial-*")) and not list(tmp_path.glob(".run.lock"))


def test_a_second_writer_is_refused_while_the_first_holds_the_lock(fmu_dir, tmp_path):
    sc = _scenario(tmp_path, fmu_dir)
    (tmp_path / ".run.lock").write_text(str(os.getpid()))  # a live process holds it
    res = _railtrack("run", "--config", sc, "--out", tmp_path / "run", "--quiet")
    assert res.returncode == 2 and "being written by another run" in res.stderr
    (tmp_path / ".run.lock").write_text("999999999")  # a dead one: taken over
    res = _railtrack("run", "--config", sc, "--out", tmp_path / "run", "--quiet", "--end-time", "0.02")
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("where", ["file", "proc"])
def test_an_unusable_out_fails_at_once_in_one_line(fmu_dir, tmp_path, where):
    sc = _scenario(tmp_path, fmu_dir)
    if where == "file":
        (tmp_path / "f").write_text("")
        out = tmp_path / "f" / "run"
    else:
        out = Path("/proc/railtrack-x")
    t0 = time.perf_counter()
    res = _railtrack("run", "--config", sc, "--out", out, "--quiet")
    assert res.returncode == 2 and res.stderr.startswith("railtrack: error: --out") and "Traceback" not in res.stderr
    assert "simulated" not in res.stdout and time.perf_counter() - t0 < 30


# --------------------------------------------------------------------------- bad values
@pytest.mark.parametrize("extra, words", [
    ('[output]\nplots = "false"', "output.plots = 'false' must be true or false"),
    ('step = "1e-4"', "step = '1e-4' must be a number"),
    ('[vehicle]\nspeed = "25"', "vehicle.speed = '25' must be a number"),
    ('[vehicle]\nx0 = "10"', "vehicle.x0 = '10' must be a number"),
])
def test_typed_toml_values(fmu_dir, tmp_path, extra, words):
    path = tmp_path / "bad.toml"
    base = _scenario(tmp_path, fmu_dir).read_text()
    # put the extra key into its own table (TOML forbids repeating one): rewrite the file
    if extra.startswith("[output]"):
        base = base.replace("plots = false", extra.split("\n", 1)[1])
    elif extra.startswith("[vehicle]"):
        base = base.replace("[irregularity]", extra.split("\n", 1)[1] + "\n[irregularity]")
    else:
        base = base.replace("end_time = 0.2", "end_time = 0.2\n" + extra)
    path.write_text(base)
    res = _railtrack("run", "--config", path, "--out", tmp_path / "run", "--quiet")
    assert res.returncode == 2 and words in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("params, words", [
    ("n_sleepers = 60.7", "track.parameters.n_sleepers = 60.7 must be an integer"),
    ("n_sleepers = 0", "track.parameters.n_sleepers = 0 is outside the accepted range"),
    ("K_g = nan", "track.parameters.K_g = nan must be a finite number"),
    ("M_s = -260.0", "M_s = -260.0 is outside the accepted range (0, inf)"),  # the FMU's own message
    ("n_sleepers = 1000000", "of memory"),
])
def test_bad_track_parameters_are_one_line_with_the_key(fmu_dir, tmp_path, params, words):
    sc = _scenario(tmp_path, fmu_dir)
    sc.write_text(sc.read_text().replace("n_sleepers = 60", params if "n_sleepers" in params
                                         else "n_sleepers = 60\n" + params))
    t0 = time.perf_counter()
    res = _railtrack("run", "--config", sc, "--out", tmp_path / "run", "--quiet")
    assert res.returncode == 2 and words in res.stderr, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert time.perf_counter() - t0 < 60 and not (tmp_path / "run").exists()


@pytest.mark.parametrize("args, words", [
    (["--step", "0"], "--step: 0 is outside the accepted range"),
    (["--step=-1e-3"], "--step: -1e-3 is outside the accepted range"),
    (["--end-time", "0"], "--end-time: 0 is outside the accepted range"),
    (["--config", "."], "is a directory"),
])
def test_bad_command_line_values(tmp_path, args, words):
    res = _railtrack("run", *args, "--out", tmp_path / "run", "--quiet")
    assert res.returncode == 2 and words in res.stderr, res.stderr
    assert "Traceback" not in res.stderr


# --------------------------------------------------------------------------- FMUs
STATELESS = '''"""Test FMU: the sprung vehicle with pythonfmu's default state (registered variables only)."""
from fmu_vehicle.railtrack_vehicle_sprung import RailtrackVehicleSprung


class RailtrackVehicleStateless(RailtrackVehicleSprung):
    def model_state(self):
        return None

    def restore_model_state(self, state):
        pass
'''


def test_a_vehicle_that_does_not_restore_its_state_is_refused_by_the_implicit_scheme(fmu_dir, tmp_path):
    import fmu_common
    import fmu_vehicle
    from fmu_vehicle.railtrack_vehicle_sprung import RailtrackVehicleSprung

    script = tmp_path / "railtrack_vehicle_stateless.py"
    script.write_text(STATELESS)
    config = {"n": 2}
    fmu = build_fmu(script, tmp_path / "stateless.fmu", [package_dir(fmu_common), package_dir(fmu_vehicle)],
                    RailtrackVehicleSprung.variable_specs(config), config)
    sc = _scenario(tmp_path, fmu_dir, vehicle=str(fmu))
    res = _railtrack("run", "--config", sc, "--out", tmp_path / "run", "--quiet")
    assert res.returncode == 2 and "does not restore its state" in res.stderr, res.stderr
    assert "--scheme extrapolated" in res.stderr and "--handle-state" in res.stderr
    ok = _railtrack("run", "--config", sc, "--out", tmp_path / "run2", "--quiet", "--scheme", "extrapolated",
                    "--end-time", "0.05")
    assert ok.returncode == 0, ok.stderr


def test_an_fmu_built_from_other_sources_is_reported(fmu_dir, tmp_path):
    src, dst = fmu_dir / "vehicle_aln668.fmu", tmp_path / "old_vehicle.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "resources/railtrack_build.json":
                cfg = json.loads(data)
                cfg["source_hash"] = "0" * 64
                data = json.dumps(cfg).encode()
            zout.writestr(item, data)
    sc = _scenario(tmp_path, fmu_dir, vehicle=str(dst))
    res = _railtrack("run", "--config", sc, "--out", tmp_path / "run", "--quiet", "--end-time", "0.05")
    assert res.returncode == 0, res.stderr
    assert "warning:" in res.stdout and "other sources than this checkout" in res.stdout
    s = _summary(tmp_path / "run")
    assert s["status"] == "completed_with_warnings" and any("old_vehicle.fmu" in w for w in s["warnings"])


def test_non_convergence_is_a_warning_with_its_count_and_worst_residual(fmu_dir, monkeypatch):
    from functools import partial

    from orchestrator.cosim import coupling
    from orchestrator.cosim.run import run
    from orchestrator.cosim.scenario import IrregularityConfig, Scenario

    monkeypatch.setitem(coupling.SCHEMES, "implicit", partial(coupling.Implicit, max_iter=1, tol=1e-14))
    sc = Scenario(track_fmu=str(fmu_dir / "track.fmu"), vehicle_fmu=str(fmu_dir / "vehicle_aln668.fmu"),
                  track_parameters={"n_sleepers": 60}, irregularity=IrregularityConfig(kind="none"),
                  end_time=0.01, plots=False)
    s = run(sc).summary
    assert s["status"] == "completed_with_warnings"
    n = s["coupling_stats"]["not_converged"]
    assert n == s["coupling_stats"]["steps"] > 0
    assert f"did not converge in {n} of {n} steps" in s["warnings"][0] and "worst residual" in s["warnings"][0]
    assert np.isfinite(s["peak_contact_force"])
