"""`railtrack export-fmu`: one FMU of the coupled system per case (an FMU Manipulation Toolbox
container). It runs in fmusim from a plain environment, FMI 2.0 and 3.0 alike; it is the same
plain Jacobi master as libcosim on the case's SSP (equal forces to round-off); it starts in the
SSP's static start; it agrees with `railtrack run` at the same step within the one-step delay's
error that docs/toolchains.md gives for libcosim; its binaries do what it declares."""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from host_tools import run_fmusim

from fmu_common.binaries import binary_problems
from orchestrator.cosim.run import run
from orchestrator.cosim.scenario import IrregularityConfig, Scenario
from orchestrator.interop.fmu_container import (
    container_description,
    container_from_ssp,
    default_experiment,
    model_identifier,
)
from orchestrator.interop.ssp import case_scenario, component_parameter_sets, export_ssp, run_libcosim, standard_cases

pytest.importorskip("fmu_manipulation_toolbox", reason="FMU Manipulation Toolbox not installed ('.[toolchains]')")
pytestmark = [pytest.mark.fmu, pytest.mark.hosts]

CASE = "HMA-RFI_17C"
STEP = 5e-6
#: the segment of the pass run in fmusim [s]: from the start, with the irregularity from t = 0
SEGMENT = 0.02
#: libcosim's error at 5e-6 s from its one-step delay (docs/toolchains.md, "Limits and accuracy": 0.25 %
#: of the peak/minimum force on the harsh case), with its rounding
DELAY_ERROR = 0.0026


@pytest.fixture(scope="module")
def harsh(fmu_dir) -> Scenario:
    """The default scenario without the irregularity's fade-in: the wheels see it from t = 0."""
    return Scenario(track_fmu=str(fmu_dir / "track.fmu"), vehicle_fmu=str(fmu_dir / "vehicle_aln668.fmu"),
                    plots=False, irregularity=IrregularityConfig(ramp=0.0))


@pytest.fixture(scope="module")
def case_ssp(harsh, tmp_path_factory) -> Path:
    """The case's SSP over the segment (what export_fmu builds its container from)."""
    return export_ssp(tmp_path_factory.mktemp("ssp") / "case.ssp", scenario=harsh,
                      cases=[c for c in standard_cases() if c.name == CASE], case=CASE, step=STEP, stop_time=SEGMENT)


@pytest.fixture(scope="module")
def containers(case_ssp, tmp_path_factory) -> dict[int, Path]:
    d = tmp_path_factory.mktemp("containers")
    return {v: container_from_ssp(case_ssp, d / f"railtrack_{v}.fmu", STEP, fmi_version=v) for v in (2, 3)}


@pytest.fixture(scope="module")
def forces(containers, fmusim, fmusim3, tmp_path_factory) -> dict[int, dict]:
    """fmusim's records of both containers over the segment, every internal step."""
    d = tmp_path_factory.mktemp("fmusim")
    out = {}
    for v, host in ((2, fmusim), (3, fmusim3)):
        proc, data = run_fmusim(host, containers[v], stop=SEGMENT, step=STEP, out=d / f"{v}.csv")
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        out[v] = data
    return out


def _forces(data: dict) -> np.ndarray:
    cols = sorted((k for k in data if k.startswith("contact.contact[") and k.endswith("].force")),
                  key=lambda k: int(k.split("[")[1].split("]")[0]))
    return np.column_stack([data[c] for c in cols])


def test_the_container_equals_libcosim_on_the_cases_ssp(case_ssp, forces):
    lc = run_libcosim(case_ssp, stop_time=SEGMENT)
    data = forces[2]
    F, t = _forces(data), data["time"]
    m = min(len(t) - 1, len(lc.time))    # fmusim's record starts at t0, libcosim's after the first step
    assert m > 0.99 * SEGMENT / STEP
    np.testing.assert_allclose(t[1:m + 1], lc.time[:m], rtol=0, atol=1e-12)
    np.testing.assert_allclose(F[1:m + 1], lc.forces[:m], rtol=1e-9, atol=0)
    assert np.ptp(F) > 5e3   # the irregularity excites the pass (not a static record)


def test_fmi3_container_equals_the_fmi2_one(forces):
    np.testing.assert_allclose(_forces(forces[3]), _forces(forces[2]), rtol=1e-12, atol=0)


def test_the_container_starts_in_the_static_start_and_agrees_with_railtrack_run(harsh, containers, forces):
    data = forces[2]
    F = _forces(data)
    with zipfile.ZipFile(containers[2]) as z:
        desc = json.loads(z.read("documentation/railtrack.json"))
    starts = {(fmu, port): value for fmu, port, value in desc["start"]}
    static = [float(starts[("contact_fmu.fmu", f"contact[{j}].force_start")]) for j in range(1, F.shape[1] + 1)]
    np.testing.assert_allclose(F[0], static, rtol=1e-12)
    z_r0 = float(starts[("contact_fmu.fmu", "contact[1].rail_displacement")])
    assert data["track.load[1].displacement"][0] == pytest.approx(z_r0, rel=1e-9)   # the track starts loaded
    case = next(c for c in standard_cases() if c.name == CASE)
    r = run(case_scenario(harsh, case).with_(step=STEP, end_time=float(data["time"][-1]), output_interval=STEP))
    for key, ours in (("peak_contact_force", F.max()), ("min_contact_force", F.min())):
        ref = r.summary[key]
        assert abs(ours - ref) <= DELAY_ERROR * ref, (key, ours, ref)


def test_every_start_value_is_the_ssp_parameter_set(case_ssp):
    desc = container_description(case_ssp, model_identifier(CASE), STEP)
    given = {(fmu.removesuffix("_fmu.fmu"), port): value for fmu, port, value in desc["start"]}
    expected = {(comp, name): value for comp, values in component_parameter_sets(case_ssp).items()
                for name, (_, value) in values.items()}
    assert given == expected
    assert desc["fmu"][0] == "contact_fmu.fmu" and desc["fmu"][-1] == "track_fmu.fmu"   # the loop is cut at the contact
    assert not (desc["auto_link"] or desc["auto_input"] or desc["auto_output"])


def test_the_containers_binaries_and_description(containers):
    for v, fmu in containers.items():
        assert binary_problems(fmu) == []
        assert default_experiment(fmu) == (0.0, SEGMENT, STEP)
        with zipfile.ZipFile(fmu) as z:
            platforms = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and n.count("/") == 2}
        assert platforms == ({"linux64"} if v == 2 else {"x86_64-linux"})
    for v in (2, 3):
        assert validate_fmu(str(containers[v])) == [], v


def test_cli_writes_the_fmu_and_refuses_bad_input_in_one_line(tmp_path):
    out = tmp_path / "x.fmu"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export-fmu", "--out", str(out),
                           "--stop-time", "0.01"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out}" in proc.stdout and "FMI 2.0 container" in proc.stdout and out.is_file()
    assert "not connected" not in proc.stderr   # the toolbox's build messages are not the user's
    for args, word in ((["--fmi", "4"], "--fmi"), (["--case", "nope"], "--case")):
        bad = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export-fmu", *args], capture_output=True,
                             text=True, timeout=120)
        assert bad.returncode == 2 and word in bad.stderr.strip().splitlines()[-1]
    missing = subprocess.run([sys.executable, "-c", "import sys; sys.modules['fmu_manipulation_toolbox'] = None; "
                              "from orchestrator.cli import main; sys.exit(main(['export-fmu', '--out', sys.argv[1]]))",
                              str(tmp_path / "y.fmu")], capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2
    (line,) = missing.stderr.strip().splitlines()
    assert "pip install" in line and "fmu-manipulation-toolbox" in line
    assert not (tmp_path / "y.fmu").exists()
