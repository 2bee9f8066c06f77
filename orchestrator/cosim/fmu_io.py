"""Loading FMUs with fmpy and exchanging values by name through pre-resolved references.

``FmuSlave`` wraps fmpy's low-level ``FMU2Slave``: value references are resolved once by
variable name, and each batch of variables (a ``Channel``) keeps a pre-allocated ctypes
array so a co-simulation step costs one fmi2GetReal/fmi2SetReal call per batch. The calls of
every step go through the FMI functions' ctypes pointers (``FMU2LoggingSlave.direct``): the
same call, count and status check as fmpy's ``_call``, without its two wrapper frames.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import shutil
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import calloc, extract, free, platform, platform_tuple, read_model_description, sharedLibraryExtension
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2True,
    fmi2Warning,
)

from fmu_common.code_identity import fmu_config
from fmu_common.remembered import remembered
from orchestrator.cosim.fmu_io3 import FMU3LoggingSlave, rate_input
from orchestrator.cosim.suggest import did_you_mean

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
#: the FMI versions of the co-simulation FMUs the master runs (fmiVersion attributes)
FMI_VERSIONS = ("2.0", "3.0")
#: FMI 3.0 variable types -> the FMI 2.0 type the master treats them as
_FMI2_TYPE = {"Float64": "Real", "Float32": "Real", **{t: "Integer" for t in (
    "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")}}
#: messages kept per instance (the newest; a failing call reports those it logged)
MESSAGES_KEPT = 50


class FmuLoadError(ValueError):
    """An FMU that cannot be used: unreadable, not FMI 2.0 or 3.0 co-simulation, or incomplete."""


class FmuCallError(FMICallException):
    """An FMI call that failed, with what the FMU logged during that call.

    ``function``, ``status`` (as FMICallException), ``instance`` (the instance name) and
    ``messages`` (the FMU's own log messages of the failing call, oldest first)."""

    def __init__(self, function: str, status: int, instance: str, messages: list[str]):
        super().__init__(function=function, status=status)
        self.instance, self.messages = instance, list(messages)
        label = _STATUS[status] if 0 <= status < len(_STATUS) else "illegal return code"
        text = f"{instance}: {function} failed with status {status} ({label})"
        self.args = (text + (": " + " | ".join(self.messages) if self.messages else
                             " (the FMU logged no message)"),)


class FMU2LoggingSlave(FMU2Slave):
    """FMU2Slave whose failing calls raise FmuCallError with the messages the FMU logged
    during the call (fmpy's own exception says only the function and the status). The class
    name must start with "FMU2": fmpy picks the FMI function prefix from it."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.log: list[tuple[int, int, str]] = []  # (sequence number, status, message)
        self._seq = 0
        self.calls = 0  # FMI function calls made (the run summary reports them per step)

    def _on_message(self, env, instance, status, category, message) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        self._seq += 1
        # the proxy doubles '%' for printf-style hosts; this host prints the text as it is
        self.log.append((self._seq, int(status), text.replace("%%", "%")))
        if len(self.log) > MESSAGES_KEPT:
            del self.log[: len(self.log) - MESSAGES_KEPT]

    def callbacks_struct(self) -> fmi2CallbackFunctions:
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._on_message)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._keep = cb  # the callbacks must outlive the instance
        return cb

    def _call(self, fname, *args):
        self.calls += 1
        start = self._seq
        try:
            return super()._call(fname, *args)
        except FMICallException as exc:
            raise self.call_error(exc.function, exc.status, start) from None

    def call_error(self, fname: str, status: int, start: int) -> FmuCallError:
        """The FmuCallError of a call to ``fname`` that returned ``status``, with the messages
        logged after the log's sequence number ``start`` (errors first, else all)."""
        msgs = [m for s, st, m in self.log if s > start and st >= 2] or \
               [m for s, st, m in self.log if s > start]
        return FmuCallError(fname, status, self.instanceName, msgs)

    def direct(self, fname: str):
        """A function ``f(*args)`` calling the FMI function ``fname`` through its ctypes
        pointer as :meth:`_call` does (counted, FmuCallError above fmi2Warning) without fmpy's
        wrapper frames: the calls of every communication step. With an FMI call logger set,
        fmpy's path (which logs each call)."""
        fn = self._functions.get(fname)
        if self.fmiCallLogger is not None or fn is None:   # (a function the FMU lacks: fmpy's error)
            return lambda *args: self._call(fname, *args)

        def call(*args):
            self.calls += 1
            start = self._seq
            status = fn(*args)
            if status > fmi2Warning:   # a warning's values are valid (as fmpy)
                raise self.call_error(fname, status, start)
            return status

        return call


@dataclass
class Channel:
    """A batch of Real variables with their value references and a reusable buffer."""

    names: tuple
    vrs: object  # ctypes array of fmi2ValueReference
    buf: object  # ctypes array of fmi2Real
    n: int
    orders: object = None  # set_derivatives': the derivative orders (1), or an FMI 3.0 FMU's rate-input Channel
    view: np.ndarray | None = None  # the buffer as a numpy array (no copy)

    def __post_init__(self):
        self.view = np.ctypeslib.as_array(self.buf)

    def array(self) -> np.ndarray:
        return self.view


def typed_value(vtype: str, text):
    """A value written as text (a modelDescription start value, an SSV value) as the Python
    value of its FMI type: Real -> float, Integer/Enumeration -> int, Boolean -> bool."""
    if vtype == "Real":
        return float(text)
    if vtype in ("Integer", "Enumeration"):
        return int(text)
    if vtype == "Boolean":
        return str(text).strip().lower() in ("true", "1")
    return text


def parameter_values(md, overrides: dict | None = None) -> dict:
    """Every parameter of a modelDescription that has a start value, typed, with ``overrides``
    (name -> value) on top: the parameter values an instance runs with."""
    out = {v.name: typed_value(v.type, v.start) for v in md.modelVariables
           if v.causality == "parameter" and v.start is not None}
    out.update(overrides or {})
    return out


_TINY = 5e-324  # the smallest positive double: the declared min of a Real that must be > 0


def parameter_problems(md, values: dict, where: str) -> list[str]:
    """What is wrong with ``values`` (name -> value) for the FMU of ``md``, one line each,
    naming ``where.<name>``: an unknown variable (with the closest name), a value of the wrong
    type (a string for a number, a fraction for an Integer, anything but true/false for a
    Boolean), a non-finite Real, or one outside the variable's declared min/max."""
    variables = {v.name: v for v in md.modelVariables}
    out = []
    for name, value in values.items():
        v = variables.get(name)
        if v is None:
            out.append(f"{where}.{name}: {md.modelName} has no variable {name!r}{did_you_mean(name, variables)}")
            continue
        label = f"{where}.{name} = {value!r}"
        is_bool, is_int = isinstance(value, bool), isinstance(value, int) and not isinstance(value, bool)
        if v.type == "Real":
            if is_bool or not isinstance(value, (int, float)) or not math.isfinite(value):
                out.append(f"{label} must be a finite number ({v.unit or 'no unit'})" if v.unit else
                           f"{label} must be a finite number")
                continue
        elif v.type in ("Integer", "Enumeration"):
            if not is_int:
                out.append(f"{label} must be an integer")
                continue
        elif v.type == "Boolean":
            if not is_bool:
                out.append(f"{label} must be true or false")
                continue
        elif not isinstance(value, str):
            out.append(f"{label} must be a string")
            continue
        lo, hi = (typed_value(v.type, b) if b is not None else None for b in (v.min, v.max))
        if v.type in ("Real", "Integer", "Enumeration") and (lo is not None and value < lo or hi is not None and value > hi):
            low = "(-inf" if lo is None else "(0" if lo == _TINY else f"[{lo}"  # min 5e-324 declares "> 0"
            out.append(f"{label} is outside the accepted range {low}, {'inf)' if hi is None else f'{hi}]'}"
                       + (f" {v.unit}" if getattr(v, "unit", None) else ""))
    return out


def check_parameter_values(path: Path, values: dict, where: str) -> None:
    """ValueError listing :func:`parameter_problems` of ``values`` for the FMU at ``path``."""
    problems = parameter_problems(read_description(Path(path)), values, where)
    if problems:
        raise ValueError("; ".join(problems))


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes (hex): which exact FMU binary a run used."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


#: modelDescriptions read, by (resolved path, size, mtime, inode): a run reads each FMU's several
#: times (parameter checks, geometry, loading), a study worker the same FMUs for every run
_DESCRIPTIONS: dict = {}
_DESCRIPTIONS_MAX = 32


def read_description(path: Path):
    """modelDescription of ``path``, with clear errors for unusable files. Cached per file
    (path, size, modification time and inode: a rebuilt or replaced FMU is read again); the
    object is shared, read it only."""
    path = Path(path)
    if path.is_dir():
        raise FmuLoadError(f"FMU file {path} is a directory, not an .fmu file")
    if not path.is_file():
        raise FmuLoadError(f"FMU file {path} does not exist")
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino)
    return remembered(_DESCRIPTIONS, key, lambda: _read_description(path), _DESCRIPTIONS_MAX)


def _read_description(path: Path):
    if not zipfile.is_zipfile(path):
        raise FmuLoadError(f"{path} is not an FMU (not a zip archive; corrupt or wrong file)")
    try:
        with zipfile.ZipFile(path) as z:
            version = ET.fromstring(z.read("modelDescription.xml")).get("fmiVersion")
    except (KeyError, ET.ParseError, zipfile.BadZipFile) as exc:
        raise FmuLoadError(f"{path}: no readable modelDescription.xml ({exc})") from None
    if version not in FMI_VERSIONS:
        raise FmuLoadError(f"{path} is an FMI {version} FMU; railtrack needs FMI 2.0 or 3.0 co-simulation")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds
        raise FmuLoadError(f"{path}: cannot read modelDescription.xml ({exc})") from None
    if md.coSimulation is None:
        raise FmuLoadError(f"{path} has no CoSimulation interface; railtrack needs FMI 2.0 or 3.0 co-simulation")
    if md.fmiVersion.startswith("3"):   # FMI 3.0 type names as the master reads them (FMI 2.0's)
        for v in md.modelVariables:
            v.type = _FMI2_TYPE.get(v.type, v.type)
    return md


def check_binary(path: Path, model_identifier: str, fmi3: bool = False) -> None:
    """FmuLoadError naming the FMU and the platforms it has binaries for, unless it has the
    shared library fmpy loads on this machine (``binaries/<platform>/<modelIdentifier><ext>``;
    FMI 3.0 names the platform by its tuple, x86_64-linux)."""
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    here = platform_tuple if fmi3 else platform
    if f"binaries/{here}/{model_identifier}{sharedLibraryExtension}" in names:
        return
    platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                        and n.split("/")[1] and not n.endswith("/")})
    has = ("binaries for " + ", ".join(platforms)) if platforms else "no binaries at all"
    raise FmuLoadError(f"{path} cannot run on this machine ({here}): it has {has}, and no "
                       f"binaries/{here}/{model_identifier}{sharedLibraryExtension}")


class FmuSlave:
    """One instantiated co-simulation FMU, driven by name."""

    def __init__(self, path: Path, instance_name: str):
        self.path = Path(path)
        self.md = read_description(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.guid = self.md.guid

        built = fmu_config(self.path).get("guid")  # an FMU built by this project records its GUID
        if built is not None and built != self.guid:
            raise FmuLoadError(f"{self.path}: modelDescription.xml has GUID {self.guid}, but the FMU was built "
                               f"with GUID {built} (its modelDescription was replaced or edited): rebuild it")
        check_binary(self.path, self.md.coSimulation.modelIdentifier, self.md.fmiVersion.startswith("3"))
        self.unzip_dir = extract(str(self.path))
        self.can_get_set_state = bool(self.md.coSimulation.canGetAndSetFMUstate)
        instantiated = False
        self.fmi3 = self.md.fmiVersion.startswith("3")
        try:
            kw = dict(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
            self.fmu = FMU3LoggingSlave(FmuCallError, **kw) if self.fmi3 else FMU2LoggingSlave(**kw)
            try:
                if self.fmi3:
                    self.fmu.instantiate_logged()
                else:
                    self.fmu.instantiate(callbacks=self.fmu.callbacks_struct(), loggingOn=False)
            except Exception as exc:  # fmpy: "Failed to instantiate model"; the FMU's log says why
                said = " | ".join(m for _, _, m in self.fmu.log) or "the FMU logged no message"
                what = "fmi3InstantiateCoSimulation" if self.fmi3 else "fmi2Instantiate"
                raise FmuLoadError(f"{self.path}: {what} failed: {said}") from exc
            instantiated = True
            # the calls of every communication step, without fmpy's wrapper frames
            self._get_real, self._set_real, self._do_step = (
                self.fmu.direct(f) for f in ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep"))
            self._set_derivatives = None if self.fmi3 else self.fmu.direct("fmi2SetRealInputDerivatives")
        finally:
            if not instantiated:  # the extracted copy goes on every path
                shutil.rmtree(self.unzip_dir, ignore_errors=True)
        self._freed = False

    # ------------------------------------------------------------------ names
    def has(self, name: str) -> bool:
        return name in self.variables

    def missing(self, names) -> list[str]:
        return [n for n in names if n not in self.variables]

    def channel(self, names) -> Channel:
        names = tuple(names)
        miss = self.missing(names)
        if miss:
            raise FmuLoadError(f"{self.path.name} lacks the variables {', '.join(miss)}")
        vrs = (ctypes.c_uint * len(names))(*[self.variables[n].valueReference for n in names])
        buf = (ctypes.c_double * len(names))()
        return Channel(names, vrs, buf, len(names))

    # ------------------------------------------------------------------ values
    def get(self, ch: Channel) -> np.ndarray:
        """Current values of the channel (a fresh copy) [units of the variables]."""
        self._get_real(self.fmu.component, ch.vrs, ch.n, ch.buf)
        return ch.view.copy()

    def set(self, ch: Channel, values) -> None:
        ch.view[:] = values
        self._set_real(self.fmu.component, ch.vrs, ch.n, ch.buf)

    @property
    def can_interpolate_inputs(self) -> bool:
        """True when the FMU takes first derivatives of its inputs: it declares
        canInterpolateInputs (FMI 2.0, fmi2SetRealInputDerivatives), or (FMI 3.0, which has no
        input derivatives in co-simulation) it has the explicit rate inputs of this project's
        interface (``load[j].speed``, ``*.force_rate``; :func:`fmu_io3.rate_input`)."""
        if self.fmi3:
            rates = [rate_input(v.name) for v in self.md.modelVariables if v.causality == "input"]
            return any(r is not None and r in self.variables for r in rates)
        return bool(self.md.coSimulation.canInterpolateInputs)

    def set_derivatives(self, ch: Channel, values) -> None:
        """First derivatives of the channel's inputs (one call): fmi2SetRealInputDerivatives
        (order 1); for an FMI 3.0 FMU, fmi3SetFloat64 of the matching rate inputs."""
        if self.fmi3:
            if ch.orders is None:   # the rate inputs' channel, made once
                ch.orders = self.channel([rate_input(n) or n for n in ch.names])
            self.set(ch.orders, values)
            return
        if ch.orders is None:
            ch.orders = (ctypes.c_int * ch.n)(*([1] * ch.n))
        ch.view[:] = values
        self._set_derivatives(self.fmu.component, ch.vrs, ch.n, ch.orders, ch.buf)

    def set_start_values(self, values: dict) -> None:
        """Set parameters/inputs by name (Real, Integer or Boolean as declared)."""
        for name, value in values.items():
            v = self.variables.get(name)
            if v is None:
                raise FmuLoadError(f"{self.path.name} has no variable {name!r}")
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self.fmu.setString([v.valueReference], [str(value)])

    def get_named(self, *names) -> list:
        out = []
        for n in names:
            v = self.variables[n]
            if v.type == "Real":
                out.append(self.fmu.getReal([v.valueReference])[0])
            elif v.type == "Boolean":
                out.append(self.fmu.getBoolean([v.valueReference])[0])
            else:
                out.append(self.fmu.getInteger([v.valueReference])[0])
        return out

    # ------------------------------------------------------------------ stepping
    def do_step(self, t: float, h: float) -> None:
        self._do_step(self.fmu.component, t, h, fmi2True)   # noSetFMUStatePriorToCurrentPoint

    def get_state(self):
        return self.fmu.getFMUstate()

    def set_state(self, state) -> None:
        self.fmu.setFMUstate(state)

    def free_state(self, state) -> None:
        self.fmu.freeFMUstate(state)

    def close(self) -> None:
        if self._freed:
            return
        self._freed = True
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        try:
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)
