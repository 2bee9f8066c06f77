"""Every binary in a built FMU implements what its modelDescription declares: the exported FMI
functions (nm for ELF, objdump for PE) against the capability flags, the check catching
pythonfmu's stock libraries (Linux and Windows) under a modelDescription that declares input
derivatives, and the stock library's stub itself (the table the check relies on)."""
from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
import pythonfmu

from fmu_common.binaries import FMI2_CS_FUNCTIONS, STOCK_IMPLEMENTS, binary_problems, declared_flags, exported_names
from fmu_common.build import INNER_SUFFIX

STOCK = Path(pythonfmu.__file__).parent / "resources" / "binaries"


def _model_id(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml")).find("CoSimulation").get("modelIdentifier")


def _with_binary(src: Path, dst: Path, platform_dir: str, data: bytes, suffix: str) -> Path:
    """``src`` with its binaries replaced by ``data`` as binaries/<platform_dir>/<id><suffix>."""
    mid = _model_id(src)
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for item in zi.infolist():
            if not item.filename.startswith("binaries/"):
                zo.writestr(item, zi.read(item))
        zo.writestr(f"binaries/{platform_dir}/{mid}{suffix}", data)
    return dst


def _stock_linux(fmu: Path) -> bytes:
    """pythonfmu's library as built into ``fmu`` (renamed beside the proxy)."""
    with zipfile.ZipFile(fmu) as z:
        return z.read(f"binaries/linux64/{_model_id(fmu)}{INNER_SUFFIX}.so")


@pytest.mark.parametrize("name", ["track.fmu", "vehicle_aln668.fmu", "vehicle_sprung.fmu", "contact.fmu"])
def test_every_built_binary_implements_what_the_model_description_declares(fmu_dir, name):
    fmu = fmu_dir / name
    assert binary_problems(fmu) == []
    with zipfile.ZipFile(fmu) as z:
        libs = [n for n in z.namelist() if n.startswith("binaries/") and Path(n).stem == _model_id(fmu)]
        flags = declared_flags(z.read("modelDescription.xml"))
    assert libs == [f"binaries/linux64/{_model_id(fmu)}.so"]   # no stock library of another platform
    assert flags["canGetAndSetFMUstate"] and flags["canSerializeFMUstate"]
    assert flags["canInterpolateInputs"] == (name != "contact.fmu")


def test_the_check_catches_pythonfmus_stock_libraries_under_declared_input_derivatives(fmu_dir, tmp_path):
    track = fmu_dir / "track.fmu"
    linux = _with_binary(track, tmp_path / "linux.fmu", "linux64", _stock_linux(track), ".so")
    win = _with_binary(track, tmp_path / "win.fmu", "win64", (STOCK / "win64" / "pythonfmu-export.dll").read_bytes(), ".dll")
    for fmu, lib in ((linux, "linux64/RailtrackTrack.so"), (win, "win64/RailtrackTrack.dll")):
        (line,) = binary_problems(fmu)
        assert lib in line and "fmi2SetRealInputDerivatives" in line and 'canInterpolateInputs="true"' in line
    # the contact FMU declares no input derivatives: the stock library does what it declares
    contact = fmu_dir / "contact.fmu"
    assert binary_problems(_with_binary(contact, tmp_path / "c.fmu", "linux64", _stock_linux(contact), ".so")) == []


def test_exports_are_read_from_elf_and_pe_alike(fmu_dir, tmp_path):
    dll = exported_names(STOCK / "win64" / "pythonfmu-export.dll")
    so = tmp_path / "stock.so"
    so.write_bytes(_stock_linux(fmu_dir / "track.fmu"))
    elf = exported_names(so)
    assert FMI2_CS_FUNCTIONS <= dll and FMI2_CS_FUNCTIONS <= elf
    assert not any(n.startswith("railtrackImplements_") for n in dll | elf)
    # a file that is no library: one line naming it
    empty = _with_binary(fmu_dir / "contact.fmu", tmp_path / "none.fmu", "linux64", b"", ".so")
    with pytest.raises(RuntimeError, match="cannot read"):
        binary_problems(empty)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_a_binary_missing_fmi_functions_is_named_with_them(fmu_dir, tmp_path):
    src = tmp_path / "few.c"
    src.write_text("int fmi2DoStep(void) { return 0; }\nint fmi2GetReal(void) { return 0; }\n")
    lib = tmp_path / "few.so"
    subprocess.run(["gcc", "-shared", "-fPIC", str(src), "-o", str(lib)], check=True)
    (line,) = binary_problems(_with_binary(fmu_dir / "contact.fmu", tmp_path / "few.fmu", "linux64",
                                           lib.read_bytes(), ".so"))
    assert "does not export" in line and "fmi2Instantiate" in line and "fmi2DoStep" not in line


_STUB = """
import ctypes, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Integer, fmi2Real, fmi2ValueReference
md = read_model_description(sys.argv[1])
f = FMU2Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1]),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="stub")
f.instantiate()
f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
vr = next(v.valueReference for v in md.modelVariables if v.name == "wheel[1].force")
print(f.dll.fmi2SetRealInputDerivatives(f.component, (fmi2ValueReference * 1)(vr), 1,
                                        (fmi2Integer * 1)(1), (fmi2Real * 1)(1.0)))
f.terminate(); f.freeInstance()
"""


def test_pythonfmus_library_stubs_input_derivatives_and_the_proxy_implements_them(fmu_dir, tmp_path):
    """The table behind the check: pythonfmu's library returns fmi2Error (3) for
    fmi2SetRealInputDerivatives, the proxy fmi2OK (0); the state functions are pythonfmu's own."""
    veh = fmu_dir / "vehicle_sprung.fmu"
    stock = _with_binary(veh, tmp_path / "stock.fmu", "linux64", _stock_linux(veh), ".so")
    status = {}
    for label, fmu in (("stock", stock), ("proxy", veh)):
        out = subprocess.run([sys.executable, "-c", _STUB, str(fmu)], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        status[label] = int(out.stdout.split()[-1])
    assert status == {"stock": 3, "proxy": 0}
    assert "fmi2SetRealInputDerivatives" not in STOCK_IMPLEMENTS
