"""Shared fixtures: FMUs are built once per test session into a temporary folder.

The project's FMU folder (scenarios that name an FMU, the CLI's default) is the checkout's
``build/`` during the tests, unless ``RAILTRACK_FMU_DIR`` is set: the suite leaves the user's
cache alone.
"""
import os
from pathlib import Path

import pytest
from fmpy import extract
from host_tools import find_fmusim

from fmu_track.build import build_track_fmu

os.environ.setdefault("RAILTRACK_FMU_DIR", str(Path(__file__).resolve().parents[1] / "build"))


@pytest.fixture(scope="session")
def fmusim() -> Path:
    """fmusim built for FMI 2.0 (tests/host_tools.py)."""
    return find_fmusim(2)


@pytest.fixture(scope="session")
def fmusim3() -> Path:
    """fmusim built for FMI 3.0 (tests/host_tools.py)."""
    return find_fmusim(3)


@pytest.fixture(scope="session")
def track_fmu(tmp_path_factory):
    """A freshly built track FMU with 4 load points."""
    return build_track_fmu(tmp_path_factory.mktemp("fmus") / "track.fmu", n_loads=4)


@pytest.fixture(scope="session")
def track_dir(track_fmu):
    """The track FMU extracted once (instantiating from one folder keeps tests fast)."""
    return extract(str(track_fmu))


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """Every project FMU (track with 4 load points, ALn 668, 2-wheel sprung vehicle)."""
    from orchestrator.cosim.build_all import build_all

    out = tmp_path_factory.mktemp("all_fmus")
    build_all(out)
    return out
