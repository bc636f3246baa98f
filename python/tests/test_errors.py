"""Bad input raises ValueError with the CLI's own message, and never crashes the interpreter."""

import numpy as np
import pytest

import hfta
from conftest import cli_error


def test_an_unknown_terrain_says_what_the_cli_says(cli, tmp_path):
    with pytest.raises(ValueError) as e:
        hfta.Terrain.load("no-such-terrain")
    p = cli("map", "no-such-terrain", "--png", tmp_path / "m.png", check=False)
    assert str(e.value) == cli_error(p)


def test_a_start_off_the_map_says_what_the_cli_says(cli, hemisphere):
    with pytest.raises(ValueError) as e:
        hfta.plan(hemisphere, (-100, 6), (32, 6), candidates=8)
    p = cli("plan", "hemisphere", "--start", "-100,6", "--goal", "32,6", "--candidates", "8",
            "--out", "/dev/null", check=False)
    assert str(e.value) == cli_error(p)


def test_a_bad_rover_file_says_what_the_cli_says(cli, hemisphere, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "p3at"\nmass_kg = -3.0\n')
    with pytest.raises(ValueError) as e:
        hfta.Rover.load(str(bad))
    p = cli("rank", "hemisphere", "--rover", bad, check=False)
    assert str(e.value) == cli_error(p)
    assert "mass_kg" in str(e.value)
    with pytest.raises(ValueError) as e2:
        hfta.rank(hemisphere, hemisphere.paths, rover=str(bad))
    assert str(e2.value) == str(e.value)


def test_a_path_off_the_map_is_refused(hemisphere):
    with pytest.raises(ValueError, match="off"):
        hfta.rank(hemisphere, [np.array([[1.0, 1.0], [500.0, 1.0]])])


@pytest.mark.parametrize(
    "call, says",
    [
        (lambda t: hfta.rank(t, [np.zeros((4, 3))]), r"\(n, 2\) array"),
        (lambda t: hfta.rank(t, "not paths"), "paths"),
        (lambda t: hfta.rank(t, np.zeros((6, 2)), offsets=[0, 4, 5]), "offsets"),
        (lambda t: hfta.rank(t, t.paths, names=["one"]), "names"),
        (lambda t: hfta.rank(t, t.paths, soil_samples=0), "soil_samples"),
        (lambda t: hfta.rank(t, t.paths, law="zigzag"), "law: one of carrot, adaptive"),
        (lambda t: hfta.rank(t, t.paths, backend="tpu"), "backend"),
        (lambda t: hfta.rank(t, t.paths, dt=1.0), "dt"),
        (lambda t: hfta.plan(t, (12, 6), (32, 6), candidates=0), "candidates"),
        (lambda t: hfta.plan(t, (np.nan, 6), (32, 6)), "start"),
        (lambda t: hfta.plan(t, (12, 6), (32, 6), time_budget=-1.0), "time budget"),
        (lambda t: hfta.plan(t, (12, 6), (32, 6), triage="pct:90,10"), "triage"),
        (lambda t: hfta.rollout_trace(t, t.paths["path1"], soil_sample=3), "soil_sample"),
        (lambda t: hfta.wheel("dry-sand", [10.0, -5.0], 0.1), "load_n.*-5.*index 1"),
        (lambda t: hfta.wheel("dry-sand", 10.0, 1.5), "slip"),
        (lambda t: hfta.wheel("mud", 10.0, 0.1), "unknown soil `mud`"),
        (lambda t: hfta.Terrain.from_arrays(np.zeros((3, 3)), 0.0), "cell_m"),
        (lambda t: hfta.Terrain.from_arrays(np.full((3, 3), np.inf), 0.1), "inf"),
        (lambda t: hfta.Terrain.from_arrays(np.zeros(9), 0.1), "2-D"),
        (lambda t: hfta.Terrain.from_arrays(np.zeros((3, 3)), 0.1, soil="mud"), "mud"),
        (lambda t: hfta.Terrain.from_arrays(np.zeros((3, 3)), 0.1, soil=np.full((3, 3), 300),
                                            soil_classes=["clay"]), "0 to 255"),
        (lambda t: hfta.Terrain.from_arrays(np.zeros((3, 3)), 0.1, soil=np.ones((3, 3), int),
                                            soil_classes=["clay"]), "indices below 1"),
        (lambda t: hfta.Terrain.from_arrays(np.zeros((3, 3)), 0.1, obstacles=np.zeros((2, 2))),
         "shape"),
        (lambda t: hfta.Terrain.from_arrays(np.zeros((3, 3)), 0.1, origin=(5e5, 4.5e6)), "origin"),
    ],
)
def test_bad_input_names_the_keyword(hemisphere, call, says):
    with pytest.raises(ValueError, match=says):
        call(hemisphere)
