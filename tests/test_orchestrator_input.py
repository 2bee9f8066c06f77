"""Bad input to the orchestrator: clear errors before any simulation step."""
import math
import zipfile

import numpy as np
import pytest

from fmu_contact.contact import HertzContact
from fmu_contact.irregularity import NoIrregularity
from orchestrator.cosim.fmu_io import FmuLoadError
from orchestrator.cosim.fmu_pair import CoupledFmus
from orchestrator.cosim.run import run
from orchestrator.cosim.scenario import IrregularityConfig, Scenario, scenario_from_dict


def test_unknown_toml_keys_name_the_key_and_the_closest_valid_one():
    with pytest.raises(ValueError, match=r"unknown key 'schme' in the scenario; did you mean 'scheme'"):
        scenario_from_dict({"schme": "jacobi"})
    with pytest.raises(ValueError, match=r"unknown key 'sped' in \[vehicle\]; did you mean 'speed'"):
        scenario_from_dict({"vehicle": {"sped": 20.0}})
    with pytest.raises(ValueError, match=r"unknown key 'trak_class' in \[irregularity\]; did you mean 'track_class'"):
        scenario_from_dict({"irregularity": {"trak_class": 3}})


@pytest.mark.parametrize("data,text", [
    ({"step": 0.0}, r"step = 0.0 is outside the accepted range \(0, inf\) s"),
    ({"step": -1e-4}, r"step = -0.0001 is outside"),
    ({"vehicle": {"speed": 0.0}}, r"vehicle.speed = 0.0 is outside the accepted range"),
    ({"vehicle": {"speed": -5.0}}, r"vehicle.speed = -5.0"),
    ({"scheme": "gauss"}, r"scheme = 'gauss' is not one of"),
    ({"irregularity": {"track_class": 7}}, r"track_class = 7 is outside the accepted range 1..6"),
    ({"irregularity": {"kind": "csv"}}, r"needs irregularity.csv"),
])
def test_bad_values_are_rejected_when_the_scenario_is_read(data, text):
    with pytest.raises(ValueError, match=text):
        scenario_from_dict(data)


@pytest.mark.fmu
def test_vehicle_longer_than_the_track_is_rejected_before_stepping(fmu_dir):
    sc = Scenario(track_fmu=str(fmu_dir / "track.fmu"), vehicle_fmu=str(fmu_dir / "vehicle_aln668.fmu"),
                  track_parameters={"n_sleepers": 30}, irregularity=Scenario().irregularity.__class__(kind="none"))
    with pytest.raises(ValueError, match=r"longer than the track \(19.5 m\)"):
        run(sc)


@pytest.mark.fmu
def test_vehicle_leaving_the_track_before_the_end_time_is_rejected(fmu_dir):
    sc = Scenario(track_fmu=str(fmu_dir / "track.fmu"), vehicle_fmu=str(fmu_dir / "vehicle_aln668.fmu"),
                  end_time=10.0)
    with pytest.raises(ValueError, match=r"front wheel reaches x = .* beyond the track"):
        run(sc)


@pytest.mark.parametrize("content,text", [
    ("x,z\n0,0\n50,0.001\n20,0\n200,0\n", "strictly increasing"),
    ("x,z\n0,0\nabc,1\n", "line 3"),
    ("x,z\n0,nan\n200,0\n", "line 2"),
    ("x,z\n0,0\n", "at least 2"),
])
@pytest.mark.fmu
def test_malformed_or_unsorted_profile_csv_is_rejected(fmu_dir, tmp_path, content, text):
    f = tmp_path / "profile.csv"
    f.write_text(content)
    sc = scenario_from_dict({"irregularity": {"kind": "csv", "csv": str(f)},
                             "track": {"fmu": str(fmu_dir / "track.fmu")},
                             "vehicle": {"fmu": str(fmu_dir / "vehicle_aln668.fmu")}})
    with pytest.raises(ValueError, match=text):
        run(sc)


@pytest.mark.fmu
def test_profile_csv_too_short_for_the_track_is_rejected(fmu_dir, tmp_path):
    f = tmp_path / "short.csv"
    f.write_text("x,z\n0,0\n50,0\n")
    sc = scenario_from_dict({"irregularity": {"kind": "csv", "csv": str(f)},
                             "track": {"fmu": str(fmu_dir / "track.fmu")},
                             "vehicle": {"fmu": str(fmu_dir / "vehicle_aln668.fmu")}})
    with pytest.raises(ValueError, match=r"covers x = \[0, 50\] m; the track needs \[0, 104\] m"):
        run(sc)


def _drop_variables(src, dst, names):
    """Copy an FMU, removing ScalarVariables from its modelDescription (a 'foreign' FMU)."""
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                root = ET.fromstring(data)
                mv = root.find("ModelVariables")
                for sv in list(mv):
                    if sv.get("name") in names:
                        mv.remove(sv)
                root.remove(root.find("ModelStructure"))
                data = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
            zout.writestr(item, data)


@pytest.mark.fmu
def test_vehicle_fmu_with_missing_variables_lists_them_all(fmu_dir, tmp_path):
    bad = tmp_path / "bad_vehicle.fmu"
    dropped = {"wheel[2].velocity", "speed", "wheel[1].static_force", "wheel[2].displacement_start"}
    _drop_variables(fmu_dir / "vehicle_sprung.fmu", bad, dropped)
    with pytest.raises(FmuLoadError) as e:
        CoupledFmus(fmu_dir / "track.fmu", bad, HertzContact(1e11), NoIrregularity(), 1e-4)
    msg = str(e.value)
    for name in dropped:  # all of them, up front (displacement_start of wheel 2 too)
        assert name in msg


@pytest.mark.fmu
def test_more_wheels_than_track_load_points(fmu_dir, tmp_path):
    from fmu_track.build import build_track_fmu

    small = build_track_fmu(tmp_path / "track2.fmu", n_loads=2)
    with pytest.raises(FmuLoadError, match=r"4 wheels but the track FMU .* has only 2 load points"):
        CoupledFmus(small, fmu_dir / "vehicle_aln668.fmu", HertzContact(1e11), NoIrregularity(), 1e-4)


@pytest.mark.fmu
def test_corrupt_and_non_fmi2_files(fmu_dir, tmp_path):
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(FmuLoadError, match="not an FMU"):
        CoupledFmus(fmu_dir / "track.fmu", junk, HertzContact(1e11), NoIrregularity(), 1e-4)
    for version, words in (("1.0", "is an FMI 1.0 FMU; railtrack needs FMI 2.0 or 3.0"),
                           ("3.0", "cannot read modelDescription.xml")):   # an FMI 2.0 description labelled 3.0
        other = tmp_path / f"fmi{version}.fmu"
        with zipfile.ZipFile(fmu_dir / "vehicle_sprung.fmu") as zin, zipfile.ZipFile(other, "w") as zout:
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = data.replace(b'fmiVersion="2.0"', f'fmiVersion="{version}"'.encode())
                zout.writestr(item, data)
        with pytest.raises(FmuLoadError, match=words):
            CoupledFmus(fmu_dir / "track.fmu", other, HertzContact(1e11), NoIrregularity(), 1e-4)
    with pytest.raises(FmuLoadError, match="does not exist"):
        CoupledFmus(fmu_dir / "track.fmu", tmp_path / "nope.fmu", HertzContact(1e11), NoIrregularity(), 1e-4)


@pytest.mark.fmu
def test_an_fmu_side_error_reaches_the_exception_text(fmu_dir):
    """The track FMU rejects a size its memory cannot hold at initialisation (each value is in
    its declared range, so the master's own check passes it); the exception names the FMI
    function, the status and the FMU's own message (logged through the instance's callback)."""
    from orchestrator.cosim.fmu_io import FmuCallError

    sc = Scenario(track_fmu=str(fmu_dir / "track.fmu"), vehicle_fmu=str(fmu_dir / "vehicle_aln668.fmu"),
                  track_parameters={"n_sleepers": 1_000_000}, irregularity=IrregularityConfig(kind="none"),
                  end_time=0.01, plots=False)
    with pytest.raises(FmuCallError) as info:
        run(sc)
    text = str(info.value)
    assert text.startswith("track: fmi2ExitInitializationMode failed with status 3 (error): ")
    assert "n_sleepers = 1000000" in text and "of memory" in text
    assert info.value.status == 3 and info.value.messages


def test_model_descriptions_are_read_once_per_file_version(fmu_dir, tmp_path):
    """read_description caches per path, size, mtime and inode: a rewritten or replaced FMU is
    read again (here a corrupt file, then another FMU, under the same name)."""
    import os
    import shutil

    from orchestrator.cosim.fmu_io import read_description

    path = tmp_path / "x.fmu"
    shutil.copy2(fmu_dir / "vehicle_sprung.fmu", path)
    md = read_description(path)
    assert read_description(path) is md and read_description(str(path)) is md
    path.write_bytes(b"not a zip at all")
    with pytest.raises(FmuLoadError, match="not an FMU"):
        read_description(path)
    tmp = tmp_path / "y.fmu"
    shutil.copy2(fmu_dir / "vehicle_aln668.fmu", tmp)
    os.replace(tmp, path)
    other = read_description(path)
    assert other is not md and other.modelName != md.modelName


def test_synthetic_profiles_are_made_once_per_setting_and_length():
    """make_profile reuses a profile for the same irregularity settings and track length (a
    study worker crosses every case over the same realisations); any other setting or length
    makes a new one; the shared profile's grid cannot be written."""
    import numpy as np

    from orchestrator.cosim.run import make_profile

    sc = Scenario(irregularity=IrregularityConfig(realization=3))
    prof = make_profile(sc, 104.0)
    assert make_profile(sc, 104.0) is prof
    other = make_profile(Scenario(irregularity=IrregularityConfig(realization=4)), 104.0)
    longer = make_profile(sc, 110.0)
    x = np.linspace(0.0, 100.0, 7)
    assert not np.allclose(other(x), prof(x)) and longer is not prof and longer.x_max == 110.0
    with pytest.raises(ValueError):
        prof._grid_z[0] = 1.0


@pytest.mark.fmu
def test_the_step_calls_report_a_failing_call_with_the_fmus_message(fmu_dir):
    """The per-step calls (FmuSlave.get/set/do_step: the ctypes functions without fmpy's
    wrapper) count each call and raise FmuCallError with the FMU's own message: a doStep at
    the wrong time, a non-finite input; a call that succeeds after them still works."""
    from orchestrator.cosim.fmu_io import FmuCallError, FmuSlave

    s = FmuSlave(fmu_dir / "vehicle_aln668.fmu", "vehicle")
    try:
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        ch = s.channel(["wheel[1].force"])
        before = s.fmu.calls
        s.do_step(0.0, 1e-3)
        with pytest.raises(FmuCallError) as info:
            s.do_step(0.0, 1e-3)
        assert str(info.value).startswith("vehicle: fmi2DoStep failed with status 3 (error): ")
        assert "does not match the FMU time" in str(info.value)
        with pytest.raises(FmuCallError) as info:
            s.set(ch, [float("nan")])
        assert info.value.function == "fmi2SetReal" and "wheel[1].force" in str(info.value)
        assert s.fmu.calls == before + 3
        s.do_step(1e-3, 1e-3)
        assert np.isfinite(s.get(s.channel(["wheel[1].displacement"]))).all()
    finally:
        s.close()


@pytest.mark.fmu
def test_an_fmu_extracted_under_a_path_with_at_sign_and_space_runs_in_fmpy(fmu_dir, tmp_path):
    """fmpy passes the FMU a resources URI of its extraction folder; a folder name with '@'
    and a space (escaped in a file URI) is decoded: the FMU instantiates, initialises and
    steps."""
    from fmpy import extract, read_model_description

    from orchestrator.cosim.fmu_io import FMU2LoggingSlave

    fmu = fmu_dir / "vehicle_aln668.fmu"
    md = read_model_description(str(fmu))
    folder = tmp_path / "user@host dir"
    extract(str(fmu), unzipdir=str(folder))
    s = FMU2LoggingSlave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=md.coSimulation.modelIdentifier,
                         instanceName="vehicle")
    s.instantiate(callbacks=s.callbacks_struct(), loggingOn=False)
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 1e-3)
        vr = next(v.valueReference for v in md.modelVariables if v.name == "wheel[1].displacement")
        assert math.isfinite(s.getReal([vr])[0])
    finally:
        s.terminate()
        s.freeInstance()
