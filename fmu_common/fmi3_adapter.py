"""FMI 3.0 co-simulation glue (pythonfmu3) over the project's FMI 2.0 slaves.

An FMI 3.0 FMU of this project runs the same slave class as its FMI 2.0 version (a
:class:`~fmu_common.slave.SafeSlave` subclass: the same physics, variable table, checks,
messages and state format) behind :class:`Fmi3Adapter`, which pythonfmu3's library calls:

- variables: ``time`` (the independent variable FMI 3.0 requires) at value reference 0, then
  every variable of the FMI 2.0 slave in its order (FMI 3.0 reference = FMI 2.0 reference + 1),
  Real as Float64, Integer as Int32, Boolean and String as themselves;
- fmi3GetFloat64/SetFloat64, GetInt32/SetInt32, Boolean, String: the slave's get_real/set_real,
  get_integer/set_integer, ... (its fast paths and checks);
- fmi3DoStep: the slave's do_step; a rejected step returns fmi3Error (with its message), as
  the FMI 2.0 proxy does;
- FMU state: the slave's own state and its serialised format;
- log messages: the slave's, into pythonfmu3's queue, with the same status numbers (ok 0 ...
  fatal 4 in both).

FMI 3.0 co-simulation has no fmi2SetRealInputDerivatives: a host sets the rate inputs
(``load[j].speed``, ``load[j].force_rate``, ``wheel[j].force_rate``) directly, with
fmi3SetFloat64 (docs/interface.md, "FMI 3.0").
"""
from __future__ import annotations

import re
from typing import Any

from pythonfmu3 import (
    Boolean,
    Float64,
    Fmi3Causality,
    Fmi3Initial,
    Fmi3Slave,
    Fmi3Status,
    Fmi3Variability,
    Int32,
    String,
)
from pythonfmu3.fmi3slave import Fmi3StepResult
from pythonfmu3.logmsg import LogMsg

_TYPES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}
_CAUSALITY = {"parameter": Fmi3Causality.parameter, "input": Fmi3Causality.input,
              "output": Fmi3Causality.output, "local": Fmi3Causality.local}
_VARIABILITY = {"fixed": Fmi3Variability.fixed, "tunable": Fmi3Variability.tunable,
                "continuous": Fmi3Variability.continuous, "discrete": Fmi3Variability.discrete}
_INITIAL = {"exact": Fmi3Initial.exact, "approx": Fmi3Initial.approx, "calculated": Fmi3Initial.calculated}


def _fmi2_type(var) -> str:
    """The FMI 2.0 type name of a pythonfmu variable (Real, Integer, Boolean, String)."""
    return type(var).__name__


class Fmi3Adapter(Fmi3Slave):
    """An FMI 3.0 slave that runs ``SLAVE`` (a SafeSlave subclass) inside it."""

    #: the FMI 2.0 slave class this FMU runs (set by the FMU's entry script)
    SLAVE: type | None = None

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        inner = self.SLAVE(instance_name=kwargs["instance_name"], resources=kwargs.get("resources"),
                           visible=kwargs.get("visible", False))
        self.inner = inner
        inner.log_queue = _Fmi3Messages(self.log_queue)   # the slave's messages, as pythonfmu3 reads them
        for attr in ("author", "description", "license", "copyright", "version"):
            if getattr(inner, attr, None) is not None:
                setattr(self, attr, getattr(inner, attr))
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, getter=lambda: inner.time))
        for vr2, var in inner.vars.items():
            kind = _fmi2_type(var)
            kw = dict(causality=_CAUSALITY[var.causality.name], variability=_VARIABILITY[var.variability.name],
                      description=var.description, getter=lambda vr=vr2: inner.vars[vr].getter())
            if var.initial is not None:
                kw["initial"] = _INITIAL[var.initial.name]
            if var.setter is not None:
                kw["setter"] = lambda v, vr=vr2: inner.vars[vr].setter(v)
            new = _TYPES[kind](var.name, start=var.start, **kw)
            self.register_variable(new)
            if new.value_reference != vr2 + 1:   # the FMI 2.0 references in order, from 0
                raise RuntimeError(f"{var.name}: value reference {new.value_reference}, expected {vr2 + 1}")

    # ------------------------------------------------------------------ values
    @staticmethod
    def _inner_vrs(vrs):
        return [vr - 1 for vr in vrs]

    def get_float64(self, vrs):
        if 0 in vrs:   # the independent variable
            return [self.inner.time if vr == 0 else self.inner.get_real([vr - 1])[0] for vr in vrs]
        return self.inner.get_real(self._inner_vrs(vrs))

    def set_float64(self, vrs, values):
        self.inner.set_real(self._inner_vrs(vrs), values)

    def get_int32(self, vrs):
        return self.inner.get_integer(self._inner_vrs(vrs))

    def set_int32(self, vrs, values):
        self.inner.set_integer(self._inner_vrs(vrs), values)

    def get_boolean(self, vrs):
        return self.inner.get_boolean(self._inner_vrs(vrs))

    def set_boolean(self, vrs, values):
        self.inner.set_boolean(self._inner_vrs(vrs), values)

    def get_string(self, vrs):
        return self.inner.get_string(self._inner_vrs(vrs))

    def set_string(self, vrs, values):
        self.inner.set_string(self._inner_vrs(vrs), values)

    # ------------------------------------------------------------------ life cycle
    def setup_experiment(self, start_time: float = 0.0):
        self.inner.setup_experiment(start_time)

    def enter_initialization_mode(self):
        self.inner.enter_initialization_mode()

    def exit_initialization_mode(self):
        self.inner.exit_initialization_mode()

    def do_step(self, current_time: float, step_size: float):
        ok = self.inner.do_step(current_time, step_size)
        return Fmi3StepResult(status=Fmi3Status.ok if ok else Fmi3Status.error)

    def terminate(self):
        self.inner.terminate()

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        return self.inner._get_fmu_state()

    def _set_fmu_state(self, state):
        self.inner._set_fmu_state(state)

    @classmethod
    def _fmu_state_to_bytes(cls, state) -> bytes:   # pythonfmu3 calls it on the class
        return cls.SLAVE._fmu_state_to_bytes(state)

    @classmethod
    def _fmu_state_from_bytes(cls, state: bytes):
        return cls.SLAVE._fmu_state_from_bytes(state)


#: FMI 2.0 function names in the slave's messages -> the FMI 3.0 function the host called
_FMI3_FUNCTIONS = {"SetReal": "SetFloat64", "GetReal": "GetFloat64", "SetInteger": "SetInt32",
                   "GetInteger": "GetInt32", "Instantiate": "InstantiateCoSimulation",
                   "GetFMUstate": "GetFMUState", "SetFMUstate": "SetFMUState", "FreeFMUstate": "FreeFMUState",
                   "SerializeFMUstate": "SerializeFMUState", "DeSerializeFMUstate": "DeserializeFMUState",
                   "SetupExperiment": "EnterInitializationMode"}


def fmi3_names(text: str) -> str:
    """``text`` with every FMI 2.0 function name (fmi2SetReal, ...) as its FMI 3.0 counterpart."""
    return re.sub(r"\bfmi2([A-Za-z]+)", lambda m: "fmi3" + _FMI3_FUNCTIONS.get(m.group(1), m.group(1)), text)


class _Fmi3Messages:
    """The FMI 2.0 slave's message queue: each message appended goes to pythonfmu3's queue (the
    list its library reads after every call) as a pythonfmu3 message; the status numbers are
    the same in both standards (ok 0 ... fatal 4)."""

    def __init__(self, target: list):
        self._target = target

    def append(self, m) -> None:
        status = int(getattr(m.status, "value", m.status))
        self._target.append(LogMsg(status, m.category, fmi3_names(m.msg), bool(getattr(m, "debug", False))))

    def clear(self) -> None:
        self._target.clear()

    def __len__(self) -> int:
        return len(self._target)

    def __iter__(self):
        return iter(self._target)
