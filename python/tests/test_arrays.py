"""Arrays in and out: shapes, dtypes, and a terrain made from arrays planning as the loaded one."""

import numpy as np
import pytest

import hfta


def test_a_loaded_terrain_gives_its_grids_as_arrays(hemisphere):
    ny, nx = hemisphere.shape
    assert (ny, nx) == (360, 440)
    h = hemisphere.heights()
    assert h.dtype == np.float32 and h.shape == (ny, nx)
    # The manifest's 2 m cap is centred at (22, 18) m: between columns 219 and 220, rows 179
    # and 180 (row 0 the southern).
    assert abs(float(np.nanmax(h)) - 2.0) < 0.01
    j, i = np.unravel_index(np.nanargmax(h), h.shape)
    assert abs(i - 219.5) <= 1 and abs(j - 179.5) <= 1
    assert hemisphere.soil_index().dtype == np.uint8
    assert hemisphere.obstacles().dtype == np.bool_
    m = hemisphere.maps()
    assert m["goodness"].dtype == np.float32 and m["goodness"].shape == (ny, nx)
    assert m["triage"].dtype == np.uint8 and set(np.unique(m["triage"])) <= {0, 1, 2}
    lo, hi = m["thresholds"]
    assert 0.0 <= lo <= hi <= 1.0
    for pts in hemisphere.paths.values():
        assert pts.dtype == np.float32 and pts.ndim == 2 and pts.shape[1] == 2


def test_a_terrain_from_its_own_arrays_plans_the_same(hemisphere):
    t = hfta.Terrain.from_arrays(
        hemisphere.heights().astype(np.float64),  # converted, as a rasterio array would be
        hemisphere.cell_m,
        soil="roams-sand",
        obstacles=hemisphere.obstacles(),
        triage="pct:20,80",  # a generated terrain's default
        name="hemisphere",
    )
    assert t.shape == hemisphere.shape and t.extent == hemisphere.extent
    a = hfta.plan(hemisphere, (12, 6), (32, 6), candidates=32, backend="cpu")
    b = hfta.plan(t, (12, 6), (32, 6), candidates=32, backend="cpu")
    assert np.array_equal(a.ranking["cost"], b.ranking["cost"])
    assert np.array_equal(a.chosen_path, b.chosen_path)


def test_soil_classes_by_index_change_the_cost():
    ny, nx = 40, 120
    h = np.zeros((ny, nx))
    idx = np.zeros((ny, nx), dtype=np.int64)
    idx[:, 60:] = 1  # the eastern half is loose sand
    firm = hfta.Terrain.from_arrays(h, 0.1, soil="wood-board")
    mixed = hfta.Terrain.from_arrays(h, 0.1, soil=idx, soil_classes=["wood-board", "dry-sand"])
    assert mixed.soil_classes == ["wood-board", "dry-sand"]
    assert np.array_equal(mixed.soil_index(), idx.astype(np.uint8))
    path = np.array([[1.0, 2.0], [11.0, 2.0]])
    e_firm = hfta.rank(firm, [path], backend="cpu")["energy_j"][0]
    e_mixed = hfta.rank(mixed, [path], backend="cpu")["energy_j"][0]
    assert e_mixed > 1.2 * e_firm, (e_firm, e_mixed)


def test_a_trace_is_one_rollout_step_by_step(hemisphere):
    path = next(iter(hemisphere.paths.values()))
    tr = hfta.rollout_trace(hemisphere, path)
    n = len(tr["t_s"])
    assert n == tr["result"]["steps"] > 10
    for k in ("t_s", "x_m", "y_m", "power_w", "slip", "v_mps", "v_cmd_mps", "omega_cmd_rps"):
        assert tr[k].dtype == np.float32 and tr[k].shape == (n,)
    assert np.all(np.diff(tr["t_s"]) > 0)
    # The energy the result reports is the trace's power integrated over its steps.
    dt = float(tr["t_s"][1] - tr["t_s"][0])
    assert abs(float(np.sum(tr["power_w"])) * dt - tr["result"]["energy_j"]) < 0.02 * tr["result"]["energy_j"]
    # The rollout the ranking made of the same path.
    table = hfta.rank(hemisphere, [path], backend="cpu")
    assert np.float32(tr["result"]["energy_j"]) == table["energy_j"][0]


def test_wheel_broadcasts_loads_against_slips():
    w = hfta.wheel("dry-sand", np.array([50.0, 100.0, 200.0]), np.array([[0.1], [0.3]]))
    for v in w.values():
        assert v.shape == (2, 3) and v.dtype == np.float32
    # More slip mobilises more of the shear capacity; more load sinks deeper.
    assert np.all(w["thrust_n"][1] > w["thrust_n"][0])
    assert np.all(np.diff(w["sinkage_m"][0]) > 0)
    scalar = hfta.wheel(hfta.soils()["dry-sand"], 100.0, 0.2)
    assert scalar["thrust_n"].shape == ()
