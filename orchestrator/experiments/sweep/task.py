"""One sweep case on a worker: the plain task function the executor runs."""
from __future__ import annotations

import os
import socket
import tempfile
import time
import traceback
from pathlib import Path

from orchestrator.experiments.sweep.spec import _LAYERS, _NAN, OUTPUTS
from orchestrator.cosim.results import is_completed


# --------------------------------------------------------------------------- one case (on a worker)


def _outputs(summary: dict) -> dict:
    out = {k: _NAN for k in OUTPUTS}
    for k in ("peak_contact_force", "min_contact_force", "dynamic_amplification", "max_subgrade_force"):
        if k in summary:
            out[k] = float(summary[k])
    for layer in _LAYERS:
        out[f"max_displacement_{layer}"] = float(summary.get("max_displacement", {}).get(layer, _NAN))
        out[f"max_acceleration_{layer}"] = float(summary.get("max_abs_acceleration", {}).get(layer, _NAN))
    if summary.get("loss_of_contact_events"):
        out["loss_of_contact_events"] = float(sum(summary["loss_of_contact_events"]))
        out["loss_of_contact_time"] = float(sum(summary["loss_of_contact_time"]))
    return out


def run_case_task(task: dict, files: dict[str, bytes]) -> dict:
    """Run one sweep case on a worker; never raises, writes nothing that outlives the call.

    task: ``case_id``, ``scenario`` (Scenario fields; file paths are the client's, kept as
    labels), ``settings``. files: role ('track.fmu', 'vehicle.fmu', 'profile.csv') -> bytes,
    written into a temporary folder the run uses and deletes. Returns ``case_id``, ``status``
    ('completed', 'failed', 'interrupted'), ``reason``, ``outputs`` (:data:`OUTPUT_UNITS`, NaN
    unless computed), ``wall_time`` [s] (the whole task), ``simulated_time`` [s], ``worker``
    and ``files`` (name -> bytes: summary.json, series.csv, plots, error.txt on failure).
    """
    from orchestrator.experiments.run_task import run_scenario

    t0 = time.perf_counter()
    out = {"case_id": task.get("case_id"), "status": "failed", "reason": "", "outputs": {k: _NAN for k in OUTPUTS},
           "wall_time": _NAN, "simulated_time": _NAN, "worker": f"{socket.gethostname()}:{os.getpid()}",
           "files": {}}
    try:
        with tempfile.TemporaryDirectory(prefix="railtrack-case-") as tmp:
            tmp = Path(tmp)
            for role, data in files.items():
                (tmp / role).write_bytes(data)
            kw = dict(task["scenario"])
            origin = {"track_fmu": kw["track_fmu"], "vehicle_fmu": kw["vehicle_fmu"]}
            irr = dict(kw["irregularity"])
            if irr.get("kind") == "csv":
                origin["csv"] = irr["csv"]
                irr["csv"] = str(tmp / "profile.csv")
            kw.update(track_fmu=str(tmp / "track.fmu"), vehicle_fmu=str(tmp / "vehicle.fmu"), irregularity=irr)
            oc = run_scenario(kw)
            out.update(status=oc.status, reason=oc.reason)
            if oc.result is None:
                out["files"]["error.txt"] = f"{oc.reason}\n\n{oc.traceback}".encode()
            else:
                s = oc.summary
                # report the client's paths, not the worker's temporary copies
                s["scenario"].update(track_fmu=origin["track_fmu"], vehicle_fmu=origin["vehicle_fmu"])
                if "csv" in origin:
                    s["scenario"]["irregularity"]["csv"] = origin["csv"]
                s["fmus"]["track"]["path"], s["fmus"]["vehicle"]["path"] = origin["track_fmu"], origin["vehicle_fmu"]
                s["sweep"] = {"case_id": task.get("case_id"), "settings": task.get("settings", {}),
                              "worker": out["worker"]}
                written = oc.result.write(tmp / "result", plots=bool(kw.get("plots", False)))
                out["files"] = {p.name: p.read_bytes() for p in written}
                out.update(outputs=_outputs(s), simulated_time=oc.simulated_time)
                if not is_completed(s["status"]):
                    out["files"]["error.txt"] = f"{s['status']}: {s['reason']}\n".encode()
    except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - staging or writing failed; the sweep goes on
        out.update(status="interrupted" if isinstance(exc, KeyboardInterrupt) else "failed",
                   reason=f"{type(exc).__name__}: {exc}")
        out["files"]["error.txt"] = f"{out['reason']}\n\n{traceback.format_exc()}".encode()
    out["wall_time"] = time.perf_counter() - t0
    return out
