"""The example a planner would run (examples/python/rank_dem.py) runs and draws its figure, and
the suite tests the installed module, not the source folder."""

import os
import pathlib
import subprocess
import sys

import pytest

import hfta
from conftest import REPO

DEM = pathlib.Path("/opt/hfta-dems/rmnp-233m.tif")


def required(var):
    return os.environ.get(var) == "1"


def test_the_module_under_test_is_the_installed_one():
    if not required("HFTA_REQUIRE_PYTHON"):
        pytest.skip("only CI (HFTA_REQUIRE_PYTHON=1) installs the wheel into a fresh venv")
    assert "site-packages" in hfta.__file__, hfta.__file__


def test_the_dem_example_ranks_and_plots(tmp_path):
    if not DEM.exists():
        msg = f"{DEM} missing (bash scripts/setup-system.sh --dems)"
        if required("HFTA_REQUIRE_DEMS"):
            pytest.fail(msg)
        pytest.skip(msg)
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        if required("HFTA_REQUIRE_PYTHON"):
            raise
        pytest.skip("no matplotlib")
    out = tmp_path / "rank.png"
    p = subprocess.run(
        [sys.executable, str(REPO / "examples" / "python" / "rank_dem.py"), str(DEM),
         "--candidates", "24", "--soil-samples", "2", "--out", str(out)],
        capture_output=True, text=True, cwd=tmp_path,
    )
    assert p.returncode == 0, p.stderr
    assert "24 candidates x 2 soil samples" in p.stdout
    assert out.stat().st_size > 20_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
