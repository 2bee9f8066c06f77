"""FMI 3.0 versions of the FMUs (`railtrack build --fmi 3`): the same slaves and variable tables
as the FMI 2.0 FMUs behind pythonfmu3; fmpy's validation; binaries that do what is declared;
the master runs FMI 3.0 FMUs and mixed FMI 2.0/3.0 pairs with the pure FMI 2.0 results bit for
bit; FMU state and serialisation; errors named as in FMI 2.0."""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from host_tools import check_ok, run_fmusim

from fmu_common.binaries import binary_problems
from orchestrator.cosim.fmu_io import FmuCallError, FmuSlave
from orchestrator.cosim.run import run
from orchestrator.cosim.scenario import Scenario
from orchestrator.interop.ssp import run_fmpy_master

pytestmark = pytest.mark.fmu

NAMES = ("track", "vehicle_aln668", "vehicle_sprung", "contact")


@pytest.fixture(scope="module")
def fmu3_dir(tmp_path_factory) -> Path:
    """The FMI 3.0 FMUs, built by `railtrack build --fmi 3` (the command under test)."""
    d = tmp_path_factory.mktemp("fmi3")
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "build", "--out", str(d), "--fmi", "3"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return d


def _variables(fmu: Path) -> dict[str, dict]:
    """name -> causality, variability, type (FMI 2.0 name), unit, min, max, start, description."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    fmi3 = root.get("fmiVersion").startswith("3")
    out = {}
    for el in root.find("ModelVariables"):
        typed = el if fmi3 else next(iter(el))
        kind = {"Float64": "Real", "Int32": "Integer"}.get(typed.tag, typed.tag)
        out[el.get("name")] = dict(causality=el.get("causality", "local"), variability=el.get("variability"),
                                   type=kind, unit=typed.get("unit"), min=typed.get("min"), max=typed.get("max"),
                                   start=typed.get("start"), description=el.get("description"))
    return out


def _dependencies(fmu: Path) -> dict[str, set[str]]:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = list(root.find("ModelVariables"))
    if root.get("fmiVersion").startswith("3"):
        by_vr = {v.get("valueReference"): v.get("name") for v in variables}
        return {by_vr[o.get("valueReference")]: {by_vr[d] for d in (o.get("dependencies") or "").split()}
                for o in root.find("ModelStructure").findall("Output")}
    names = [v.get("name") for v in variables]
    return {names[int(u.get("index")) - 1]: {names[int(d) - 1] for d in (u.get("dependencies") or "").split()}
            for u in root.find("ModelStructure/Outputs").findall("Unknown")}


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmu_has_the_fmi2_variable_table_and_validates(fmu_dir, fmu3_dir, name):
    f2, f3 = fmu_dir / f"{name}.fmu", fmu3_dir / f"{name}_fmi3.fmu"
    assert validate_fmu(str(f3)) == []
    md2, md3 = read_model_description(str(f2)), read_model_description(str(f3))
    assert md3.fmiVersion == "3.0" and md3.coSimulation.modelIdentifier == md2.coSimulation.modelIdentifier
    assert md3.coSimulation.canGetAndSetFMUstate and md3.coSimulation.canSerializeFMUstate
    v2, v3 = _variables(f2), _variables(f3)
    assert v3.pop("time")["causality"] == "independent"
    if name == "contact":   # FMI 3.0 declares the fixed String parameters' start the same way
        for n in [n for n, v in v2.items() if v["type"] == "String"]:
            assert v3[n]["type"] == "String"
            v2[n]["start"] = v3[n]["start"]
    assert v3 == v2
    de2, de3 = md2.defaultExperiment, md3.defaultExperiment
    assert (de3.startTime, de3.stopTime, de3.stepSize) == (de2.startTime, de2.stopTime, de2.stepSize)
    assert _dependencies(f3) == _dependencies(f2)


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_binaries_do_what_the_model_description_declares(fmu3_dir, name):
    fmu = fmu3_dir / f"{name}_fmi3.fmu"
    assert binary_problems(fmu) == []
    with zipfile.ZipFile(fmu) as z:
        platforms = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and n.count("/") == 2}
    assert "x86_64-linux" in platforms


def _headline(track: Path, vehicle: Path, **kw) -> tuple:
    s = run(Scenario(track_fmu=str(track), vehicle_fmu=str(vehicle), plots=False, end_time=0.1, **kw)).summary
    assert s["status"].startswith("completed"), s.get("stop_reason")
    return s["peak_contact_force"], s["min_contact_force"], s["max_subgrade_force"], s["scheme"]


@pytest.mark.parametrize("scheme", ["auto", "implicit"])
def test_mixed_fmi2_and_fmi3_pairs_equal_the_fmi2_pair_bit_for_bit(fmu_dir, fmu3_dir, scheme):
    t2, t3 = fmu_dir / "track.fmu", fmu3_dir / "track_fmi3.fmu"
    v2, v3 = fmu_dir / "vehicle_aln668.fmu", fmu3_dir / "vehicle_aln668_fmi3.fmu"
    ref = _headline(t2, v2, scheme=scheme)
    assert ref[3] == ("feedthrough" if scheme == "auto" else "implicit")
    for track, vehicle in ((t3, v2), (t2, v3), (t3, v3)):
        assert _headline(track, vehicle, scheme=scheme) == ref, (track.name, vehicle.name)


def test_fmi3_track_state_and_serialisation_restore_the_step(fmu3_dir):
    """Save, step, restore, step again: the same outputs; a serialised state restores in a
    second instance."""
    def started(name):
        s = FmuSlave(fmu3_dir / "track_fmi3.fmu", name)
        s.set_start_values({"n_sleepers": 20, "load[1].x": 5.0, "load[1].force": 2e4, "load[1].speed": 10.0})
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        return s

    a = started("a")
    ch = a.channel(["load[1].displacement", "probe.subgrade_force"])
    a.do_step(0.0, 1e-4)
    state = a.get_state()
    a.do_step(1e-4, 1e-4)
    first = a.get(ch)
    a.set_state(state)
    a.do_step(1e-4, 1e-4)
    np.testing.assert_array_equal(a.get(ch), first)
    a.set_state(state)
    data = a.fmu.serializeFMUState(state)
    b = started("b")
    b.set_state(b.fmu.deserializeFMUState(data))
    b.do_step(1e-4, 1e-4)
    np.testing.assert_array_equal(b.get(ch), first)
    a.free_state(state)
    a.close()
    b.close()


def test_fmi3_errors_name_the_input_as_in_fmi2(fmu_dir, fmu3_dir):
    bad = {"n_sleepers": 160, "zone_start_fraction": 0.9, "zone_end_fraction": 0.5}
    with pytest.raises(FmuCallError) as exc:
        run(Scenario(track_fmu=str(fmu3_dir / "track_fmi3.fmu"), vehicle_fmu=str(fmu_dir / "vehicle_aln668.fmu"),
                     plots=False, end_time=0.05, track_parameters=bad))
    text = str(exc.value)
    assert "fmi3ExitInitializationMode" in text and "zone_start_fraction = 0.9 must be < zone_end_fraction" in text
    assert "fmi2" not in text


#: fmusim runs of each FMI 3.0 FMU, from a plain environment (as the FMI 2.0 host tests)
RUNS = 20
SMALL_TRACK = {"n_sleepers": 10, "n_modes_rail": 20, "n_modes_subballast": 20}


@pytest.mark.hosts
@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmusim_runs_every_fmu_from_a_plain_environment(fmusim3, fmu3_dir, tmp_path, name):
    sv = SMALL_TRACK if name == "track" else {}

    def one(i):
        return run_fmusim(fmusim3, fmu3_dir / f"{name}_fmi3.fmu", stop=1e-4, start_values=sv, out=tmp_path / f"{i}.csv")

    with ThreadPoolExecutor(2) as pool:  # two processes at a time (2 cores)
        runs = list(pool.map(one, range(RUNS)))
    for proc, _ in runs:
        check_ok(proc)
    assert len(runs[0][1]["time"]) == 2


@pytest.mark.hosts
def test_fmi3_fmusim_gets_the_error_and_the_static_load(fmusim3, fmu_dir, fmu3_dir, tmp_path):
    """A rejected parameter is an error with its message (the proxy's fmi3Error); the track
    under a static load gives the FMI 2.0 track's deflection in fmusim."""
    proc, _ = run_fmusim(fmusim3, fmu3_dir / "contact_fmi3.fmu", start_values={"c_h": -1.0}, out=tmp_path / "x.csv")
    assert proc.returncode != 0
    assert "c_h = -1.0 is outside the accepted range" in proc.stdout + proc.stderr
    sv = {**SMALL_TRACK, "load[1].x": 3.25, "load[1].force": 1e4}
    p3, d3 = run_fmusim(fmusim3, fmu3_dir / "track_fmi3.fmu", stop=1e-3, start_values=sv, out=tmp_path / "t3.csv")
    check_ok(p3)
    s2 = FmuSlave(fmu_dir / "track.fmu", "t2")
    s2.set_start_values(sv)
    s2.fmu.setupExperiment(startTime=0.0)
    s2.fmu.enterInitializationMode()
    s2.fmu.exitInitializationMode()
    ch = s2.channel(["load[1].displacement"])
    for k in range(10):
        s2.do_step(k * 1e-4, 1e-4)
    assert d3["load[1].displacement"][-1] == pytest.approx(float(s2.get(ch)[0]), rel=1e-12)
    s2.close()


def test_an_fmi3_ssp_runs_in_the_fmpy_master_as_the_fmi2_one(tmp_path):
    """`railtrack export-ssp --fmi 3` (the project's FMI 3.0 FMUs, the contact FMU built as FMI
    3.0 too) gives the FMI 2.0 package's forces bit for bit in the project's fmpy master
    (libcosimpy 0.0.6 and fmpy's simulate_ssp take FMI 2.0 FMUs only: docs/toolchains.md). The
    packages are written by the command in a process of their own: a build after FMI 3.0 FMUs
    were loaded here would find pythonfmu3 without its binaries (refused in one line)."""
    runs = {}
    for v in (2, 3):
        ssp = tmp_path / f"{v}.ssp"
        proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export-ssp", "--fmi", str(v), "--out", str(ssp),
                               "--stop-time", "2e-4"], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        assert f"FMI {v}.0 FMUs" in proc.stdout
        with zipfile.ZipFile(ssp) as z:
            versions = {ET.fromstring(zipfile.ZipFile(z.open(n)).read("modelDescription.xml")).get("fmiVersion")
                        for n in z.namelist() if n.endswith(".fmu")}
        assert versions == {f"{v}.0"}
        runs[v] = run_fmpy_master(ssp, stop_time=2e-4)
    np.testing.assert_array_equal(runs[3].forces, runs[2].forces)
    assert len(runs[3].time) == 40


def test_an_fmi3_build_after_fmi3_fmus_were_loaded_is_refused_in_one_line(fmu3_dir, tmp_path):
    """In a process that loaded an FMI 3.0 FMU first, pythonfmu3 is the FMU's bundled copy."""
    code = ("import sys; from orchestrator.cosim.fmu_io import FmuSlave; s = FmuSlave(sys.argv[1], 'c'); "
            "from fmu_contact.build import build_contact_fmu\n"
            "try:\n build_contact_fmu(sys.argv[2], 4, fmi_version=3)\n"
            "except RuntimeError as e:\n print(e); sys.exit(2)")
    proc = subprocess.run([sys.executable, "-c", code, str(fmu3_dir / "contact_fmi3.fmu"), str(tmp_path / "c.fmu")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    (line,) = proc.stdout.strip().splitlines()
    assert "build the FMUs before loading" in line and not (tmp_path / "c.fmu").exists()


def test_cli_builds_the_fmi3_fmus(fmu3_dir, tmp_path):
    assert sorted(p.name for p in fmu3_dir.glob("*.fmu")) == sorted(f"{n}_fmi3.fmu" for n in NAMES)
    bad = subprocess.run([sys.executable, "-m", "orchestrator.cli", "build", "--out", str(tmp_path), "--fmi", "4"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--fmi" in bad.stderr.strip().splitlines()[-1]
