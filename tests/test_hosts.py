"""The FMUs in hosts that are not Python: fmusim (the Modelica Association's Reference-FMUs
host) and the project's minimal C host (tests/hosts/minihost.c), each run from a plain
environment (``env -i PATH=/usr/bin:/bin HOME=...``: no LD_PRELOAD, PYTHONHOME or PYTHONPATH).

fmusim comes from ``RAILTRACK_FMUSIM``, ``fmusim`` on PATH, or is built by
tests/hosts/fmusim/build.sh into build/fmusim (.ci/run builds it first). Without it the
fmusim tests skip, unless ``RAILTRACK_REQUIRE_HOSTS=1`` (set by .ci/run) makes that a failure.
"""
from __future__ import annotations

import json
import math
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from host_tools import PLAIN, check_ok, run_fmusim, unavailable

from fmu_common.code_identity import source_hash

pytestmark = [pytest.mark.fmu, pytest.mark.hosts]

ROOT = Path(__file__).resolve().parents[1]
HOSTS = Path(__file__).resolve().parent / "hosts"
#: a small track (10 sleepers) keeps each fmusim run well under a second
SMALL_TRACK = {"n_sleepers": 10, "n_modes_rail": 20, "n_modes_subballast": 20}
RUNS = 20  # repeated runs of each FMU: every one must exit with code 0


@pytest.fixture(scope="session")
def minihost(tmp_path_factory) -> Path:
    import fmpy

    if shutil.which("gcc") is None:
        unavailable("gcc not found (needed for the minimal C host)")
    exe = tmp_path_factory.mktemp("minihost") / "minihost"
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    subprocess.run(["gcc", "-O1", "-Wall", f"-I{headers}", str(HOSTS / "minihost.c"), "-o", str(exe), "-ldl"],
                   check=True)
    return exe


@pytest.fixture(scope="session")
def unzipped(fmu_dir, tmp_path_factory):
    """Every FMU extracted once, into a folder whose name has a space, a '%', an '@' and non-ASCII letters."""
    base = tmp_path_factory.mktemp("hosts") / "fmus é%ü@x"
    out = {}
    for fmu in sorted(Path(fmu_dir).glob("*.fmu")):
        d = base / fmu.stem
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
        (d / "binaries" / "linux64").chmod(0o755)
        for so in (d / "binaries" / "linux64").iterdir():
            so.chmod(0o755)
        out[fmu.stem] = d
    return out


def start_of(fmu, name):
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    for sv in root.iter("ScalarVariable"):
        if sv.get("name") == name:
            return float(next(iter(sv)).get("start"))
    raise KeyError(name)


# ---------------------------------------------------------------------------------- fmusim
def test_fmusim_track_at_rest_then_static_load_of_winkler_order(fmusim, fmu_dir, tmp_path):
    from fmu_track.parameters import TrackParameters

    fmu = Path(fmu_dir) / "track.fmu"
    proc, d = run_fmusim(fmusim, fmu, start_values=SMALL_TRACK, out=tmp_path / "rest.csv")
    check_ok(proc)
    for j in range(1, 5):  # no load: the rail stays at its equilibrium
        assert np.all(d[f"load[{j}].displacement"] == 0.0)
    assert np.all(d["probe.rail.displacement"] == 0.0)
    # a static 100 kN load mid-track (full-length default track): Hetényi's Winkler beam
    # w = P beta / (2 k), k = series stiffness of the sleeper column / d, gives the order
    P, p = 1e5, TrackParameters()
    proc, d = run_fmusim(fmusim, fmu, start_values={"load[1].x": 50 * p.d, "load[1].force": P},
                         out=tmp_path / "static.csv")
    check_ok(proc)
    k = 1.0 / (1 / p.K_p + 1 / p.K_b + 1 / p.K_oc + 1 / p.K_g) / p.d
    beta = (k / (4 * p.EI_r)) ** 0.25
    w = d["load[1].displacement"]
    assert 0.3 < w[0] / (P * beta / (2 * k)) < 3.0
    assert np.allclose(w, w[0], rtol=1e-6)  # static start: it stays there


@pytest.mark.parametrize("name", ["vehicle_aln668", "vehicle_sprung"])
def test_fmusim_vehicle_at_rest_and_falling_without_contact_force(fmusim, fmu_dir, tmp_path, name):
    fmu = Path(fmu_dir) / f"{name}.fmu"
    proc, d = run_fmusim(fmusim, fmu, out=tmp_path / "rest.csv")
    check_ok(proc)  # default wheel forces = the static loads: at rest
    wheels = sorted({k.split("]")[0] + "]" for k in d if k.startswith("wheel[")})
    for w in wheels:
        assert np.all(np.abs(d[f"{w}.velocity"]) < 1e-9)
    # zero contact force: each wheel loses its static load, so it starts to fall at
    # a = static_force / unsprung mass (gravity plus the released suspension preload)
    h = 1e-5
    proc, d = run_fmusim(fmusim, fmu, stop=2 * h, step=h, start_values={f"{w}.force": 0.0 for w in wheels},
                         out=tmp_path / "fall.csv")
    check_ok(proc)
    assert d["time"][1] == pytest.approx(h)
    for w in wheels:
        m = start_of(fmu, "wheelsets.mass") / 2 if name == "vehicle_aln668" else start_of(fmu, f"{w}.mass")
        a = d[f"{w}.static_force"][1] / m
        assert d[f"{w}.velocity"][1] == pytest.approx(a * h, rel=1e-3)


def test_fmusim_contact_force_is_hertz(fmusim, fmu_dir, tmp_path):
    c_h, delta = 8.0e10, 1.0e-4  # N/m^1.5, m
    proc, d = run_fmusim(fmusim, Path(fmu_dir) / "contact.fmu", out=tmp_path / "c.csv",
                         start_values={"c_h": c_h, "contact[1].wheel_displacement": delta})
    check_ok(proc)
    assert d["contact[1].force"][0] == pytest.approx(c_h * delta ** 1.5, rel=1e-12)
    assert np.all(d["contact[2].force"] == 0.0)


def test_fmusim_bad_parameter_is_an_error_not_a_crash(fmusim, fmu_dir, tmp_path):
    proc, _ = run_fmusim(fmusim, Path(fmu_dir) / "contact.fmu", start_values={"c_h": -1.0}, out=tmp_path / "x.csv")
    assert 0 < proc.returncode < 128, proc.returncode  # fmusim's own error exit, no signal
    assert "c_h = -1.0 is outside the accepted range [0, inf]" in proc.stdout + proc.stderr


def test_fmusim_state_saved_and_restored_in_a_new_process(fmusim, fmu_dir, tmp_path):
    """fmusim restores --initial-fmu-state-file before initialisation (allowed by FMI 2.0)."""
    fmu = Path(fmu_dir) / "track.fmu"
    sv = dict(SMALL_TRACK, **{"load[1].x": 3.25, "load[1].force": 1e5, "load[1].force_rate": 1e7})
    state = tmp_path / "state.bin"
    first, _ = run_fmusim(fmusim, fmu, stop=2e-4, start_values=sv, extra=["--final-fmu-state-file", str(state)],
                          out=tmp_path / "a.csv")
    check_ok(first)
    cont, d = run_fmusim(fmusim, fmu, stop=4e-4, extra=["--start-time", "0.0002", "--initial-fmu-state-file",
                                                        str(state)], out=tmp_path / "b.csv")
    check_ok(cont)
    whole, ref = run_fmusim(fmusim, fmu, stop=4e-4, start_values=sv, out=tmp_path / "c.csv")
    check_ok(whole)
    assert d["time"][-1] == pytest.approx(4e-4)
    for name in ("load[1].displacement", "load[1].velocity", "probe.rail.acceleration"):
        assert d[name][-1] == ref[name][-1], name
    assert ref["load[1].velocity"][-1] != 0.0  # the continuation has something to get right


@pytest.mark.parametrize("name", ["track", "vehicle_aln668", "vehicle_sprung", "contact"])
def test_fmusim_repeated_runs_exit_cleanly(fmusim, fmu_dir, tmp_path, name):
    sv = SMALL_TRACK if name == "track" else {}
    from concurrent.futures import ThreadPoolExecutor

    def one(i):
        return run_fmusim(fmusim, Path(fmu_dir) / f"{name}.fmu", stop=1e-4, start_values=sv,
                          out=tmp_path / f"{i}.csv")[0].returncode

    with ThreadPoolExecutor(2) as pool:  # two processes at a time (2 cores)
        codes = list(pool.map(one, range(RUNS)))
    assert codes == [0] * RUNS


def test_fmusim_wrong_python_is_a_clear_error(fmusim, fmu_dir, tmp_path):
    fmu = Path(fmu_dir) / "vehicle_sprung.fmu"
    proc, _ = run_fmusim(fmusim, fmu, env={"RAILTRACK_PYTHON": "/nonexistent/python3"}, out=tmp_path / "x.csv")
    text = proc.stdout + proc.stderr
    assert 0 < proc.returncode < 128 and "cannot use RAILTRACK_PYTHON=/nonexistent/python3" in text, text
    # a wrong PYTHONHOME (once: an exit inside fmi2Instantiate) does not matter any more
    proc, d = run_fmusim(fmusim, fmu, env={"PYTHONHOME": "/nonexistent"}, out=tmp_path / "y.csv")
    check_ok(proc)


# ---------------------------------------------------------------------------------- minimal C host
def run_host(minihost, *args):
    proc = subprocess.run([str(minihost), *map(str, args)], env=PLAIN, capture_output=True, text=True, timeout=300)
    values = {}
    for line in proc.stdout.splitlines():
        where, _, kv = line.rpartition(": ")
        k, _, v = kv.partition("=")
        values.setdefault(Path(where).name, {})[k] = float(v)
    return proc, values


def test_minihost_three_fmus_in_one_process_and_repeated_load_unload(minihost, unzipped):
    dirs = [unzipped["track"], unzipped["vehicle_aln668"], unzipped["contact"]]
    proc, v = run_host(minihost, "-n", 5, *dirs)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert set(v) == {"track", "vehicle_aln668", "contact"}
    assert all(math.isfinite(x) for d in v.values() for x in d.values())
    assert v["vehicle_aln668"]["wheel[1].static_force"] > 0
    # load, step, free and dlclose each FMU in turn, three times, in one process
    proc, _ = run_host(minihost, "-S", "-r", 3, "-n", 2, *dirs)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("track: track_length=") == 3


@pytest.mark.parametrize("form", ["1", "3", "L", "P"])
def test_minihost_resource_uri_forms(minihost, unzipped, form):
    """file:/p, file:///p, file://localhost/p and fully percent-encoded (the folder has ' ', '%', '@', é, ü)."""
    proc, v = run_host(minihost, "-u", form, "-n", 1, "-s", "c_h=1e11", "-s", "contact[1].wheel_displacement=1e-4",
                       unzipped["contact"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert v["contact"]["contact[1].force"] == pytest.approx(1e11 * 1e-6, rel=1e-12)


def test_minihost_refuses_a_second_different_build(minihost, unzipped, tmp_path):
    other = tmp_path / "contact_other"
    shutil.copytree(unzipped["contact"], other)
    res = other / "resources"
    with open(res / "fmu_contact" / "contact.py", "a", encoding="utf-8") as f:
        f.write("\n# another build\n")
    cfg = json.loads((res / "railtrack_build.json").read_text(encoding="utf-8"))
    cfg["package_hashes"]["fmu_contact"] = source_hash([res / "fmu_contact"])
    (res / "railtrack_build.json").write_text(json.dumps(cfg), encoding="utf-8")
    proc, v = run_host(minihost, "-n", 1, unzipped["contact"], other)
    assert proc.returncode == 1
    assert "already runs other code as 'fmu_contact'" in proc.stderr, proc.stderr[-3000:]
    assert "fmi2Instantiate returned NULL" in proc.stderr
    # the same build twice (two extractions) is fine
    same = tmp_path / "contact_same"
    shutil.copytree(unzipped["contact"], same)
    proc, v = run_host(minihost, "-n", 1, unzipped["contact"], same)
    assert proc.returncode == 0, proc.stderr[-3000:]
