"""What an FMU's binaries export against what its modelDescription declares.

A binary must export every FMI 2.0 (3.0) co-simulation function, and implement those that the
modelDescription's capability flags promise. Every library exports all the names (pythonfmu's
library has stubs that return fmi2Error for what it does not do), so "implemented" is read
from the binary too: the project's proxy exports ``railtrackImplements_<function>`` for each
function it implements beyond pythonfmu's library (``error_proxy.c``); pythonfmu's library
implements :data:`STOCK_IMPLEMENTS` (tests/test_binaries.py checks its stub on Linux).
Exports are read with binutils (``nm`` for ELF, ``objdump -p`` for PE), which read both
formats on Linux.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

#: the functions every FMI 2.0 co-simulation binary exports (FMI 2.0.4, sections 2.1 and 4.2)
FMI2_CS_FUNCTIONS = frozenset("""
fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset
fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean
fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize
fmi2SerializeFMUstate fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative
fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus
fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus
""".split())

#: the functions every FMI 3.0 co-simulation binary exports: the common ones and co-simulation's
#: (FMI 3.0, sections 2.3 and 4.2; model exchange's and scheduled execution's left out)
FMI3_CS_FUNCTIONS = frozenset("""
fmi3GetVersion fmi3SetDebugLogging fmi3InstantiateCoSimulation fmi3FreeInstance
fmi3EnterInitializationMode fmi3ExitInitializationMode fmi3EnterEventMode fmi3Terminate fmi3Reset
fmi3GetFloat32 fmi3GetFloat64 fmi3GetInt8 fmi3GetUInt8 fmi3GetInt16 fmi3GetUInt16 fmi3GetInt32
fmi3GetUInt32 fmi3GetInt64 fmi3GetUInt64 fmi3GetBoolean fmi3GetString fmi3GetBinary fmi3GetClock
fmi3SetFloat32 fmi3SetFloat64 fmi3SetInt8 fmi3SetUInt8 fmi3SetInt16 fmi3SetUInt16 fmi3SetInt32
fmi3SetUInt32 fmi3SetInt64 fmi3SetUInt64 fmi3SetBoolean fmi3SetString fmi3SetBinary fmi3SetClock
fmi3GetNumberOfVariableDependencies fmi3GetVariableDependencies fmi3GetFMUState fmi3SetFMUState
fmi3FreeFMUState fmi3SerializedFMUStateSize fmi3SerializeFMUState fmi3DeserializeFMUState
fmi3GetDirectionalDerivative fmi3GetAdjointDerivative fmi3EnterConfigurationMode
fmi3ExitConfigurationMode fmi3GetIntervalDecimal fmi3GetIntervalFraction fmi3GetShiftDecimal
fmi3GetShiftFraction fmi3SetIntervalDecimal fmi3SetIntervalFraction fmi3SetShiftDecimal
fmi3SetShiftFraction fmi3EvaluateDiscreteStates fmi3UpdateDiscreteStates fmi3EnterStepMode
fmi3GetOutputDerivatives fmi3DoStep
""".split())

#: capability flag of <CoSimulation> (true) -> the functions it needs implemented (FMI 2.0)
FLAG_FUNCTIONS = {
    "canGetAndSetFMUstate": ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate"),
    "canSerializeFMUstate": ("fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"),
    "canInterpolateInputs": ("fmi2SetRealInputDerivatives",),
    "providesDirectionalDerivative": ("fmi2GetDirectionalDerivative",),
}

#: the same for FMI 3.0
FLAG_FUNCTIONS_3 = {
    "canGetAndSetFMUState": ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState"),
    "canSerializeFMUState": ("fmi3SerializedFMUStateSize", "fmi3SerializeFMUState", "fmi3DeserializeFMUState"),
    "providesDirectionalDerivatives": ("fmi3GetDirectionalDerivative",),
    "providesAdjointDerivatives": ("fmi3GetAdjointDerivative",),
}

#: the flag-dependent functions pythonfmu's and pythonfmu3's own libraries implement (their state
#: functions; cppfmu's fmi_functions.cpp forwards them to the slave)
STOCK_IMPLEMENTS = frozenset(FLAG_FUNCTIONS["canGetAndSetFMUstate"] + FLAG_FUNCTIONS["canSerializeFMUstate"]
                             + FLAG_FUNCTIONS_3["canGetAndSetFMUState"] + FLAG_FUNCTIONS_3["canSerializeFMUState"])

MARKER = "railtrackImplements_"


def exported_names(path: Path) -> set[str]:
    """Names a shared library exports (ELF .so: ``nm -D --defined-only``; PE .dll: the export
    table of ``objdump -p``). RuntimeError when binutils are missing or cannot read it."""
    path = Path(path)
    if path.suffix == ".dll":
        tool = shutil.which("objdump")
        cmd = [tool, "-p", str(path)]
    else:
        tool = shutil.which("nm")
        cmd = [tool, "-D", "--defined-only", str(path)]
    if tool is None:
        raise RuntimeError(f"{cmd[0] if cmd[0] else 'nm/objdump'} not found: install binutils to read {path.name}'s exports")
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{Path(cmd[0]).name} cannot read {path.name}: {res.stderr.strip()}")
    if path.suffix == ".dll":   # the export table: "[ordinal] name" rows after "[Ordinal/Name Pointer] Table"
        table = res.stdout.split("[Ordinal/Name Pointer] Table", 1)
        rows = table[1] if len(table) == 2 else ""
        return set(re.findall(r"^\s*\[\s*\d+\]\s+(\S+)\s*$", rows, flags=re.M))
    return {line.split()[-1] for line in res.stdout.splitlines() if len(line.split()) >= 3}


def fmi_tables(md_xml: bytes) -> tuple[frozenset, dict]:
    """(the functions every binary exports, flag -> functions) for the modelDescription's FMI version."""
    major = ET.fromstring(md_xml).get("fmiVersion", "2.0").split(".")[0]
    if major == "3":
        return FMI3_CS_FUNCTIONS, FLAG_FUNCTIONS_3
    if major == "2":
        return FMI2_CS_FUNCTIONS, FLAG_FUNCTIONS
    raise ValueError(f"fmiVersion {major!r}: only FMI 2.0 and 3.0 co-simulation are checked")


def declared_flags(md_xml: bytes) -> dict[str, bool]:
    """The <CoSimulation> capability flags of a modelDescription (absent: false)."""
    cs = ET.fromstring(md_xml).find("CoSimulation")
    return {flag: cs is not None and cs.get(flag, "false") == "true" for flag in fmi_tables(md_xml)[1]}


def binary_problems(fmu: Path) -> list[str]:
    """What the binaries of ``fmu`` do not do that its modelDescription declares, one line
    each (empty: every binary implements everything declared)."""
    fmu = Path(fmu)
    problems = []
    with zipfile.ZipFile(fmu) as z, tempfile.TemporaryDirectory() as d:
        md = z.read("modelDescription.xml")
        model_id = ET.fromstring(md).find("CoSimulation").get("modelIdentifier")
        functions, flags = fmi_tables(md)
        needed = {fn for flag, on in declared_flags(md).items() if on for fn in flags[flag]}
        libs = [n for n in z.namelist() if n.startswith("binaries/") and Path(n).stem == model_id
                and Path(n).suffix in (".so", ".dll", ".dylib")]
        if not libs:
            return [f"{fmu.name}: no binary binaries/<platform>/{model_id}.*"]
        for name in libs:
            target = Path(d) / name.replace("/", "_")
            target.write_bytes(z.read(name))
            names = exported_names(target)
            missing = sorted(functions - names)
            if missing:
                problems.append(f"{fmu.name}: {name} does not export {', '.join(missing)}")
            implements = STOCK_IMPLEMENTS | {n[len(MARKER):] for n in names if n.startswith(MARKER)}
            for fn in sorted(needed - implements):
                flag = next(f for f, fns in flags.items() if fn in fns)
                problems.append(f"{fmu.name}: {name} does not implement {fn}, which {flag}=\"true\" needs")
    return problems
