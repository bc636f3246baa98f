"""What hfta from Python costs beyond the library, and what it saves over the CLI.

    python python/benches/bench_python.py [--plans 21] [--ranks 100] [--hfta target/release/hfta]

1. Overhead: hfta-512 (`hfta.plan` on hemisphere, 12,6 -> 32,6, 512 candidates) timed around
   the Python call, the ranking and chosen path read back as arrays, against the library's own
   wall time of the same plan (`Plan.times["total_s"]`, measured inside the Rust call). Medians.
2. Repeated ranking: 100 `hfta.rank` calls on one loaded terrain against 100 `hfta rank`
   processes doing the same (each starts, loads the terrain and builds its buffers again), on
   four workloads: the hemisphere's four shipped paths under 1 and 4 soil samples, and on the
   SRTM DEM of `setup-system.sh --dems` four 1.8 km candidates of a husky plan and their first
   100 m.

Both backends are the CPU (`backend="cpu"`, `--backend cpu`): `auto` probes for a GPU, which the
module does once per process and the CLI once per call. Build the module with `--release`
(`maturin develop --release`) and name a release CLI for figures worth quoting.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import tempfile
import time

import numpy as np

import hfta

REPO = pathlib.Path(__file__).resolve().parents[2]


def overhead(runs):
    t = hfta.Terrain.load("hemisphere")
    walls, lib = [], []
    for k in range(runs + 2):
        t0 = time.perf_counter()
        p = hfta.plan(t, (12, 6), (32, 6), candidates=512, backend="cpu")
        _ = (p.ranking, p.chosen_path)
        wall = time.perf_counter() - t0
        if k >= 2:  # the first calls warm caches and the thread pool
            walls.append(wall)
            lib.append(p.times["total_s"])
    over = [w - l for w, l in zip(walls, lib)]
    mw, ml, mo = statistics.median(walls), statistics.median(lib), statistics.median(over)
    print(f"hfta-512 from Python, {runs} plans: median wall {mw * 1e3:.1f} ms, library "
          f"{ml * 1e3:.1f} ms, overhead {mo * 1e3:.2f} ms = {100 * mo / ml:.2f}% of the plan "
          f"(min {100 * min(over) / ml:.2f}%, max {100 * max(over) / ml:.2f}%)")
    return mo / ml


def ranks(n, exe, spec, paths, soil_samples, rover, what):
    """`n` rankings of `paths` on terrain `spec`: `hfta.rank` on one loaded terrain against
    `n` `hfta rank` processes. Returns (Python s per call, CLI s per call)."""
    t = hfta.Terrain.load(spec)
    with tempfile.TemporaryDirectory() as d:
        f = pathlib.Path(d) / "paths.json"
        f.write_text(json.dumps({"paths": [
            {"name": k, "points": v.astype(float).tolist()} for k, v in paths.items()]}))
        kw = dict(soil_samples=soil_samples, rover=rover, backend="cpu")
        first = hfta.rank(t, paths, **kw)  # warm
        t0 = time.perf_counter()
        for _ in range(n):
            hfta.rank(t, paths, **kw)
        py_s = (time.perf_counter() - t0) / n
        cmd = [exe, "rank", spec, "--paths", str(f), "--soil-samples", str(soil_samples),
               "--rover", rover, "--backend", "cpu"]
        t0 = time.perf_counter()
        for _ in range(n):
            subprocess.run(cmd, cwd=REPO, check=True, capture_output=True)
        cli_s = (time.perf_counter() - t0) / n
    reached = int(sum(first["outcome"] == "reached"))
    print(f"| {what} | {len(paths)} x {soil_samples} ({reached} reached) | "
          f"{1e3 * py_s:.1f} | {1e3 * cli_s:.1f} | {cli_s / py_s:.1f}x |")
    return py_s, cli_s


def first_metres(pts, m):
    """The first `m` metres of a path's points."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    k = int(np.searchsorted(np.cumsum(seg), m)) + 2
    return pts[:max(k, 2)]


def rank_workloads(n, exe):
    print(f"\n{n} rankings each, ms per call (hfta.rank on one loaded terrain; hfta rank, a "
          f"process that loads it):\n")
    print("| terrain, paths | paths x soil samples | hfta.rank | hfta rank | ratio |")
    print("|---|---|---|---|---|")
    hemi = hfta.Terrain.load("hemisphere").paths
    ranks(n, exe, "hemisphere", hemi, 1, "rocky8", "hemisphere (generated, 0.16 M cells), its 4 paths")
    ranks(n, exe, "hemisphere", hemi, 4, "rocky8", "hemisphere, its 4 paths")
    dem = pathlib.Path("/opt/hfta-dems/sierra-srtmgl3.tif")
    if not dem.exists():
        print(f"({dem} missing: bash scripts/setup-system.sh --dems)")
        return
    husky = str(REPO / "rovers" / "husky.toml")
    t = hfta.Terrain.load(str(dem))
    p = hfta.plan(t, (75000, 75000), (76500, 76000), rover=husky, candidates=4, backend="cpu")
    legs = {f"c{k}": c for k, c in enumerate(p.candidates)}
    ranks(n, exe, str(dem), legs, 1, husky, "SRTM DEM (4.2 M cells), 4 candidates of 1.8 km")
    short = {k: first_metres(v, 100.0) for k, v in legs.items()}
    ranks(n, exe, str(dem), short, 1, husky, "SRTM DEM, their first 100 m")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", type=int, default=21)
    ap.add_argument("--ranks", type=int, default=100)
    ap.add_argument("--hfta", default=str(REPO / "target" / "release" / "hfta"))
    a = ap.parse_args()
    print(f"hfta {hfta.__version__} from {hfta.__file__}; load {os.getloadavg()[0]:.2f}")
    overhead(a.plans)
    rank_workloads(a.ranks, a.hfta)


if __name__ == "__main__":
    main()
