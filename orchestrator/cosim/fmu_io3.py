"""FMI 3.0 co-simulation FMUs behind the FMI 2.0 calls the master makes.

:class:`FMU3LoggingSlave` is fmpy's ``FMU3Slave`` with the messages of each call kept (as
``fmu_io.FMU2LoggingSlave``) and the FMI 2.0 names the master uses: setupExperiment (kept
for fmi3EnterInitializationMode, which takes the start time), getReal/setReal (Float64),
getInteger/setInteger (Int32), getBoolean/setBoolean, get/set/freeFMUstate. :func:`direct`
gives the per-step calls with FMI 2.0's argument lists. Input derivatives, which FMI 3.0
co-simulation does not have, become the FMU's explicit rate inputs (:func:`rate_input`).
"""
from __future__ import annotations

import ctypes

from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3Warning


def rate_input(name: str) -> str | None:
    """The explicit rate input that carries the first derivative of input ``name`` in this
    project's interface (docs/interface.md): ``load[j].x`` -> ``load[j].speed``,
    ``<name>.force`` -> ``<name>.force_rate``; None for any other input."""
    if name.endswith(".x"):
        return name[:-2] + ".speed"
    if name.endswith(".force"):
        return name + "_rate"
    return None


class FMU3LoggingSlave(FMU3Slave):
    """FMU3Slave whose failing calls raise the master's FmuCallError with the messages the FMU
    logged during the call, and that answers the FMI 2.0 calls of the master. The class name
    must start with "FMU3": fmpy picks the FMI function prefix from it."""

    def __init__(self, error_class, **kwargs):
        super().__init__(**kwargs)
        self.log: list[tuple[int, int, str]] = []  # (sequence number, status, message)
        self._seq = 0
        self.calls = 0
        self._error_class = error_class
        self._start_time = 0.0
        self._kept = None

    def _on_message(self, env, status, category, message) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        self._seq += 1
        self.log.append((self._seq, int(status), text.replace("%%", "%")))
        del self.log[:-50]

    def instantiate_logged(self) -> None:
        self.instantiate(loggingOn=False, logMessage=self._on_message)   # errors and warnings come anyway

    def _call(self, fname, *args):
        self.calls += 1
        start = self._seq
        try:
            return super()._call(fname, *args)
        except FMICallException as exc:
            raise self.call_error(exc.function, exc.status, start) from None

    def call_error(self, fname: str, status: int, start: int):
        msgs = [m for s, st, m in self.log if s > start and st >= 2] or [m for s, st, m in self.log if s > start]
        return self._error_class(fname, status, self.instanceName, msgs)

    def _checked(self, fname: str, fn):
        def call(*args):
            self.calls += 1
            start = self._seq
            status = fn(*args)
            if status > fmi3Warning:
                raise self.call_error(fname, status, start)
            return status

        return call

    def direct(self, fname: str):
        """The per-step call ``fname`` (an FMI 2.0 name) with FMI 2.0's arguments, through the
        FMI 3.0 function's ctypes pointer: fmi2GetReal/fmi2SetReal (c, vrs, n, values),
        fmi2DoStep (c, t, h, noSetFMUStatePriorToCurrentPoint)."""
        if fname == "fmi2GetReal":
            f = self._checked("fmi3GetFloat64", self._functions["fmi3GetFloat64"])
            return lambda c, vrs, n, buf: f(c, vrs, n, buf, n)
        if fname == "fmi2SetReal":
            f = self._checked("fmi3SetFloat64", self._functions["fmi3SetFloat64"])
            return lambda c, vrs, n, buf: f(c, vrs, n, buf, n)
        if fname == "fmi2DoStep":
            f = self._checked("fmi3DoStep", self._functions["fmi3DoStep"])
            out = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
            refs = [ctypes.byref(o) for o in out]
            return lambda c, t, h, no_set: f(c, t, h, no_set, *refs)
        raise KeyError(f"{fname} has no FMI 3.0 counterpart here")

    # ------------------------------------------------------------------ FMI 2.0 names
    def setupExperiment(self, tolerance=None, startTime=0.0, stopTime=None):
        self._start_time = float(startTime)

    def enterInitializationMode(self, tolerance=None, startTime=None, stopTime=None):
        return super().enterInitializationMode(tolerance=tolerance,
                                               startTime=self._start_time if startTime is None else startTime,
                                               stopTime=stopTime)

    def getReal(self, vr):
        return self.getFloat64(vr)

    def setReal(self, vr, values):
        return self.setFloat64(vr, values)

    def getInteger(self, vr):
        return self.getInt32(vr)

    def setInteger(self, vr, values):
        return self.setInt32(vr, values)

    def getFMUstate(self):
        return self.getFMUState()

    def setFMUstate(self, state):
        return self.setFMUState(state)

    def freeFMUstate(self, state):
        return self.freeFMUState(state)
