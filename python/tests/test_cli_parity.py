"""hfta from Python against the hfta CLI: the same plan and the same ranking, bit for bit."""

import json

import numpy as np

import hfta

# Fields of a plan file that are wall-clock measurements, not results.
TIMED = ("times", "throughput")


def _f32(values):
    return np.asarray(values, dtype=np.float64).astype(np.float32)


def assert_same_ranking(table, ranking_json):
    """Every column of the Python table equals the CLI's JSON ranking, float32 bit for bit
    (serde_json writes each f32 as the shortest decimal that reads back to it)."""
    assert list(table["name"]) == [s["name"] for s in ranking_json]
    assert list(table["outcome"]) == [s["outcome"] for s in ranking_json]
    assert list(table["candidate"]) == [s["candidate"] for s in ranking_json]
    for col, key in [
        ("energy_j", "energy_j"),
        ("path_error_ms", "path_error_ms"),
        ("time_s", "time_s"),
        ("mean_slip", "mean_slip"),
        ("slip_dist_m", "slip_dist_m"),
        ("cost_mean", "cost_mean"),
        ("cost_cvar90", "cost_cvar90"),
        ("p_fail", "p_fail"),
    ]:
        want = _f32([s[key] for s in ranking_json])
        assert np.array_equal(table[col].view(np.uint32), want.view(np.uint32)), col
    epm = _f32([s.get("energy_per_m", np.nan) for s in ranking_json])
    assert np.array_equal(table["energy_per_m"], epm, equal_nan=True)


def test_hfta512_plan_is_the_cli_plan_bit_for_bit(cli, hemisphere, tmp_path):
    cli_out = tmp_path / "cli.json"
    cli("plan", "hemisphere", "--start", "12,6", "--goal", "32,6", "--out", cli_out,
        "--backend", "cpu")
    p = hfta.plan(hemisphere, (12, 6), (32, 6), backend="cpu")
    py_out = tmp_path / "py.json"
    p.to_json(py_out)
    a, b = json.loads(cli_out.read_text()), json.loads(py_out.read_text())
    for k in TIMED:
        a.pop(k), b.pop(k)
    for it in a["refinement"] + b["refinement"]:
        it.pop("wall_s", None)
    assert a == b
    assert len(a["ranking"]) == 512
    assert_same_ranking(p.ranking, a["ranking"])
    chosen = p.chosen
    assert chosen["name"] == a["chosen"]["name"]
    assert np.array_equal(chosen["points"], _f32(a["chosen"]["points"]))
    assert np.array_equal(p.chosen_path, _f32(a["chosen"]["points"]))


def test_a_refined_plan_under_soil_samples_is_the_cli_plan(cli, hemisphere, tmp_path):
    cli_out = tmp_path / "cli.json"
    cli("plan", "hemisphere", "--start", "12,6", "--goal", "32,6", "--out", cli_out,
        "--candidates", "64", "--iterations", "3", "--soil-samples", "4", "--rank-by", "cvar",
        "--seed", "5", "--backend", "cpu")
    p = hfta.plan(hemisphere, (12, 6), (32, 6), candidates=64, iterations=3, soil_samples=4,
                  rank_by="cvar", seed=5, backend="cpu")
    want = json.loads(cli_out.read_text())
    assert_same_ranking(p.ranking, want["ranking"])
    assert len(p.iterations) == len(want["refinement"]) == 3
    # Ranked on CVaR: the table's cost is the CVaR column.
    assert np.array_equal(p.ranking["cost"], p.ranking["cost_cvar90"])


def test_rank_of_given_paths_is_the_cli_rank(cli, hemisphere, tmp_path):
    paths = {name: pts for name, pts in hemisphere.paths.items()}
    f = tmp_path / "paths.json"
    f.write_text(json.dumps({"paths": [
        {"name": n, "points": pts.astype(float).tolist()} for n, pts in paths.items()]}))
    out = tmp_path / "rank.json"
    cli("rank", "hemisphere", "--paths", f, "--soil-samples", "8", "--rover", "p3at",
        "--out", out, "--backend", "cpu")
    table = hfta.rank(hemisphere, paths, soil_samples=8, rover="p3at", backend="cpu")
    assert_same_ranking(table, json.loads(out.read_text())["ranking"])
    # The same paths as a list, and as a ragged batch, rank the same.
    names = list(paths)
    as_list = hfta.rank(hemisphere, list(paths.values()), names=names, soil_samples=8,
                        rover="p3at", backend="cpu")
    stacked = np.concatenate(list(paths.values()))
    offsets = np.cumsum([0] + [len(p) for p in paths.values()]).tolist()
    ragged = hfta.rank(hemisphere, stacked, offsets=offsets, names=names, soil_samples=8,
                       rover=hfta.Rover.load("p3at"), backend="cpu")
    for t in (as_list, ragged):
        assert np.array_equal(t["cost"], table["cost"])
        assert list(t["name"]) == list(table["name"])
