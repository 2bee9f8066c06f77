"""A trivial SafeSlave (y[j] = gain * u[j]) used to test the FMU glue and to measure
the cost floor of an FMU round trip (set, doStep, get)."""
from fmu_common.slave import SafeSlave
from fmu_common.variables import VarSpec


class RailtrackEcho(SafeSlave):
    """Echo FMU: outputs y[j] = gain * u[j] after each doStep."""

    @staticmethod
    def variable_specs(config):
        n = int(config.get("n", 2))
        specs = [VarSpec("gain", "parameter", "Real", "1", "output gain", 1.0, positive=True)]
        specs += [VarSpec(f"u[{j}]", "input", "Real", "N", f"input {j}", 0.0) for j in range(1, n + 1)]
        specs += [VarSpec(f"y[{j}]", "output", "Real", "N", f"gain * u[{j}]", 0.0) for j in range(1, n + 1)]
        return specs

    def on_initialize(self):
        self.check_parameters()
        self.n = sum(1 for s in self.specs if s.causality == "input")
        self._pairs = [(f"y[{j}]", f"u[{j}]") for j in range(1, self.n + 1)]

    def on_step(self, t, h):
        g, vals = self.values["gain"], self.values
        for y, u in self._pairs:
            vals[y] = g * vals[u]
