"""Fixtures of the Python suite: the repository, the ``hfta`` binary, shipped terrains."""

import os
import pathlib
import subprocess

import pytest

import hfta

REPO = pathlib.Path(__file__).resolve().parents[2]


def _binary():
    """The CLI to compare with: $HFTA_BIN, else the newest of target/{release,debug}/hfta."""
    given = os.environ.get("HFTA_BIN")
    if given:
        return pathlib.Path(given)
    found = [REPO / "target" / p / "hfta" for p in ("release", "debug")]
    found = [p for p in found if p.exists()]
    return max(found, key=lambda p: p.stat().st_mtime) if found else None


@pytest.fixture(scope="session")
def cli():
    """Run the hfta CLI in the repository (where `terrains/` is); returns the finished process.
    Without a binary the CLI comparisons skip, except in CI (HFTA_REQUIRE_PYTHON=1), where a
    missing binary is a failure."""
    exe = _binary()
    if exe is None or not exe.exists():
        msg = f"no hfta binary (set HFTA_BIN or run `cargo build`); looked for {exe}"
        if os.environ.get("HFTA_REQUIRE_PYTHON") == "1":
            pytest.fail(msg)
        pytest.skip(msg)

    def run(*args, check=True):
        p = subprocess.run(
            [str(exe), *map(str, args)], cwd=REPO, capture_output=True, text=True
        )
        if check and p.returncode != 0:
            raise AssertionError(f"hfta {' '.join(map(str, args))} failed:\n{p.stderr}")
        return p

    return run


@pytest.fixture(scope="session")
def hemisphere():
    return hfta.Terrain.load("hemisphere")


def cli_error(proc):
    """The CLI's message: stderr's `hfta: error: ` line, without that prefix."""
    lines = [l for l in proc.stderr.splitlines() if l.startswith("hfta: error: ")]
    assert proc.returncode != 0 and lines, proc.stderr
    return lines[-1][len("hfta: error: "):]
