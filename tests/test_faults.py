"""Fault injection through the command line, in subprocesses: what a fault does to a run and
what is kept of it.

Sweeps: worker processes killed mid-sweep (every worker once, on 2 workers and on 1), a case
whose FMU kills every worker that runs it, an FMU that rejects a value, the staging folders
that killed workers leave.
"""
import json
import os
import signal
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from orchestrator.experiments.parallel import ALLOWED_FAILURES
from orchestrator.experiments.sweep import read_summary
from orchestrator.experiments.sweep.task import STAGE_PREFIX, remove_stale_stages

REPO = Path(__file__).parents[1]


# --------------------------------------------------------------------------- helpers


def _sweep_toml(path: Path, fmu_dir: Path, speeds: list[float], extra: str = "") -> Path:
    """Short cases: N = 40 sleepers, 0.05 s, extrapolated coupling, FRA class 6, one per speed."""
    path.write_text(f"""
mode = "cases"
[base]
scheme = "extrapolated"
end_time = 0.05
margin = 3.0
[base.track]
fmu = {json.dumps(str(fmu_dir / "track.fmu"))}
[base.track.parameters]
n_sleepers = 40
[base.vehicle]
fmu = {json.dumps(str(fmu_dir / "vehicle_aln668.fmu"))}
[base.irregularity]
kind = "fra"
track_class = 6
[[cases]]
speed = {json.dumps(speeds)}
{extra}""", encoding="utf-8")
    return path


def _sweep(cfg: Path, out: Path, workers: int, tmp: Path) -> subprocess.Popen:
    """`railtrack sweep` in a subprocess whose temporary folder is ``tmp``."""
    tmp.mkdir(exist_ok=True)
    cmd = [sys.executable, "-m", "orchestrator.cli", "sweep", str(cfg), "--out", str(out),
           "--workers", str(workers), "--quiet", "--no-plots"]
    env = {**os.environ, "TMPDIR": str(tmp), "PYTHONPATH": os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
    return subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _worker_processes(pid: int) -> list:
    """The Dask worker processes under ``pid`` (started by multiprocessing's spawn)."""
    import psutil

    out = []
    for p in psutil.Process(pid).children(recursive=True):
        try:
            if "spawn_main" in " ".join(p.cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


def _rows_written(out: Path) -> int:
    summary = out / "summary.csv"
    return max(0, len(summary.read_text().splitlines()) - 1) if summary.exists() else 0


def _crashing_vehicle(src: Path, dest: Path) -> Path:
    """A copy of the ALn 668 vehicle FMU whose first fmi2DoStep kills its host process (SIGKILL,
    as a crash or the out-of-memory killer would). Its slave module has another name, so a
    worker that imported the original one still loads this one."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        module = zin.read("resources/slavemodule.txt").decode().strip()
        for item in zin.infolist():
            name, data = item.filename, zin.read(item.filename)
            if name == f"resources/{module}.py":
                name = "resources/railtrack_crash_on_step.py"
                data += (b"\n\nimport os as _os, signal as _signal\n\n\n"
                         b"def _crash(self, *args, **kwargs):\n    _os.kill(_os.getpid(), _signal.SIGKILL)\n\n\n"
                         b"RailtrackVehicleAln668.do_step = _crash\n")
            elif name == "resources/slavemodule.txt":
                data = b"railtrack_crash_on_step"
            elif name == "resources/railtrack_build.json":   # another build: another case id
                data = json.dumps({**json.loads(data), "fault": "kills its host process"}).encode()
            zout.writestr(name, data)
    return dest


# --------------------------------------------------------------------------- sweeps


@pytest.mark.fmu
@pytest.mark.parametrize("workers", [2, 1])
def test_sweep_completes_when_every_worker_is_killed_once(fmu_dir, tmp_path, workers):
    """kill -9 of every worker process once, after the first case is recorded: the nanny starts
    a fresh process, the cases that were running run again there, every case completes."""
    speeds = [20.0, 21.0, 22.0, 23.0, 24.0]
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    proc = _sweep(_sweep_toml(tmp_path / "sweep.toml", fmu_dir, speeds), out, workers, tmp)
    deadline = time.monotonic() + 120
    while proc.poll() is None and _rows_written(out) < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    killed = _worker_processes(proc.pid)
    rows_before_kill = _rows_written(out)
    for p in killed:
        os.kill(p.pid, signal.SIGKILL)
    text, _ = proc.communicate(timeout=180)
    assert len(killed) == workers and rows_before_kill < len(speeds), "the kill came too late to test anything"

    assert proc.returncode == 0, text
    rows = read_summary(out)
    assert len(rows) == len(speeds) and all(r["status"] == "completed" for r in rows), rows
    # the cases recorded after the kill ran on the replacement processes
    pids = {json.loads((out / "cases" / r["case_id"] / "case.json").read_text())["worker"].rsplit(":", 1)[1]
            for r in rows}
    assert pids - {str(p.pid) for p in killed}
    # the killed workers' staging folders were removed by the tasks after them
    assert not list(tmp.glob(f"{STAGE_PREFIX}*"))


@pytest.mark.fmu
def test_case_that_kills_every_worker_is_failed_with_a_reason_and_the_others_complete(fmu_dir, tmp_path):
    """A vehicle FMU that kills its host: Dask runs the case on ALLOWED_FAILURES + 1 workers,
    then the case is recorded failed with a one-line reason; an FMU that rejects a value gives
    its own message; the other cases complete, exit code 1."""
    crash = _crashing_vehicle(fmu_dir / "vehicle_aln668.fmu", tmp_path / "vehicle_crash.fmu")
    extra = (f"[[cases]]\nspeed = 23.0\nvehicle = {json.dumps(str(crash))}\n"
             '[[cases]]\nspeed = 24.0\n"track.parameters.K_g" = nan\n')
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    proc = _sweep(_sweep_toml(tmp_path / "sweep.toml", fmu_dir, [20.0, 21.0], extra), out, 2, tmp)
    text, _ = proc.communicate(timeout=180)

    assert proc.returncode == 1, text
    rows = {float(r["speed"]): r for r in read_summary(out)}
    assert sorted(rows) == [20.0, 21.0, 23.0, 24.0]
    assert [rows[v]["status"] for v in (20.0, 21.0)] == ["completed", "completed"]
    died = rows[23.0]
    assert died["status"] == "failed"
    assert died["reason"].startswith(f"worker died {ALLOWED_FAILURES + 1} times while running this case"), died
    assert "\n" not in died["reason"]
    assert died["reason"] in (out / "cases" / died["case_id"] / "error.txt").read_text()
    rejected = rows[24.0]
    assert rejected["status"] == "failed" and "K_g = nan is not a finite number" in rejected["reason"], rejected
    assert "K_g = nan is not a finite number" in (out / "cases" / rejected["case_id"] / "error.txt").read_text()
    assert not list(tmp.glob(f"{STAGE_PREFIX}*"))


def test_only_staging_folders_of_dead_processes_on_this_host_are_removed(tmp_path):
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    done.wait()
    host = socket.gethostname()
    dead = tmp_path / f"{STAGE_PREFIX}{done.pid}-{host}-abc"
    alive = tmp_path / f"{STAGE_PREFIX}{os.getppid()}-{host}-def"
    mine = tmp_path / f"{STAGE_PREFIX}{os.getpid()}-{host}-ghi"
    other_host = tmp_path / f"{STAGE_PREFIX}{done.pid}-{host}-2-jkl"
    for d in (dead, alive, mine, other_host):
        (d / "sub").mkdir(parents=True)
    assert remove_stale_stages(tmp_path) == [dead]
    assert not dead.exists() and alive.exists() and mine.exists() and other_host.exists()
