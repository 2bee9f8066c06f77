"""The results folder's rule: a complete earlier result is replaced only by a complete new one;
an incomplete one goes beside it (``<name>.incomplete``); locks of dead or recycled processes
are taken over, live ones refused in one line that says how to clear them."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from orchestrator.cosim.output_dir import INCOMPLETE_SUFFIX, OutputError, ResultsFolder
from orchestrator.cosim.results import run_is_complete


def _result(folder, status: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps({"status": status}))


def _commit(out, status: str, overwrite: bool = True):
    with ResultsFolder(out, overwrite=overwrite, is_complete=run_is_complete) as folder:
        _result(folder.staging, status)
        return folder.commit(complete=status == "completed")


def _status(folder) -> str:
    return json.loads((folder / "summary.json").read_text())["status"]


def test_an_incomplete_result_never_replaces_a_complete_one(tmp_path):
    out = tmp_path / "run"
    incomplete = tmp_path / f"run{INCOMPLETE_SUFFIX}"
    # into an empty place: the incomplete result goes where it was asked
    assert _commit(out, "interrupted") == out and _status(out) == "interrupted"
    # a complete one replaces an incomplete one
    assert _commit(out, "completed") == out and _status(out) == "completed"
    (out / "plot.png").write_bytes(b"old")
    # an incomplete one goes beside the complete one, which stays file for file
    assert _commit(out, "failed") == incomplete and _status(incomplete) == "failed"
    assert _status(out) == "completed" and (out / "plot.png").read_bytes() == b"old"
    # a newer incomplete one replaces the older incomplete one whole
    (incomplete / "stale.txt").write_text("x")
    assert _commit(out, "interrupted") == incomplete and _status(incomplete) == "interrupted"
    assert not (incomplete / "stale.txt").exists()
    # a complete one replaces the complete one whole; nothing hidden is left
    assert _commit(out, "completed") == out and not (out / "plot.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", f"run{INCOMPLETE_SUFFIX}"]


def test_without_a_judge_any_folder_with_files_is_kept_from_an_incomplete_result(tmp_path):
    out = tmp_path / "study"
    (out / "anything").mkdir(parents=True)
    (out / "anything" / "f").write_text("x")
    with ResultsFolder(out, overwrite=True) as folder:
        (folder.staging / "new").write_text("y")
        assert folder.commit(complete=False) == folder.incomplete
    assert (out / "anything" / "f").read_text() == "x"


def test_the_kept_entries_stay_with_the_folder_not_with_the_incomplete_result(tmp_path):
    out = tmp_path / "study"
    _result(out, "completed")
    (out / "sensitivity").mkdir()
    with ResultsFolder(out, overwrite=True, is_complete=run_is_complete) as folder:
        _result(folder.staging, "completed")
        folder.commit(complete=True, keep=lambda name: name == "sensitivity")
    assert (out / "sensitivity").is_dir()


def test_a_live_lock_is_refused_in_one_line_that_says_how_to_clear_it(tmp_path):
    out = tmp_path / "run"
    (tmp_path / ".run.lock").write_text(str(os.getpid()))  # this live process holds it
    with pytest.raises(OutputError) as err:
        ResultsFolder(out).__enter__()
    text = str(err.value)
    assert "\n" not in text and str(os.getpid()) in text and "delete the lock" in text


def test_a_lock_whose_pid_was_reused_by_a_later_process_is_taken_over(tmp_path):
    out = tmp_path / "run"
    # this process's pid with another start time: the lock's writer is gone, the pid reused
    (tmp_path / ".run.lock").write_text(f"{os.getpid()} 1")
    with ResultsFolder(out) as folder:
        pid, started = (tmp_path / ".run.lock").read_text().split()
        assert int(pid) == os.getpid() and started != "1"
        folder.commit()
    assert not (tmp_path / ".run.lock").exists()


def test_a_dead_processes_lock_is_taken_over(tmp_path):
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (tmp_path / ".run.lock").write_text(proc.stdout.strip())   # that process has exited
    with ResultsFolder(tmp_path / "run") as folder:
        folder.commit()
    assert (tmp_path / "run").is_dir()
