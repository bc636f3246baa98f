"""What hfta from Python costs beyond the library, and what it saves over the CLI.

    python python/benches/bench_python.py [--plans 21] [--ranks 100] [--hfta target/release/hfta]

1. Overhead: hfta-512 (`hfta.plan` on hemisphere, 12,6 -> 32,6, 512 candidates) timed around
   the Python call, the ranking and chosen path read back as arrays, against the library's own
   wall time of the same plan (`Plan.times["total_s"]`, measured inside the Rust call). Medians.
2. Repeated ranking: 100 `hfta.rank` calls on one loaded terrain (its four shipped paths, 4 soil
   samples) against 100 `hfta rank` processes doing the same (each loads the terrain again).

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


def ranks(n, exe):
    t = hfta.Terrain.load("hemisphere")
    paths = t.paths
    with tempfile.TemporaryDirectory() as d:
        f = pathlib.Path(d) / "paths.json"
        f.write_text(json.dumps({"paths": [
            {"name": k, "points": v.astype(float).tolist()} for k, v in paths.items()]}))
        hfta.rank(t, paths, soil_samples=4, backend="cpu")  # warm
        t0 = time.perf_counter()
        for _ in range(n):
            hfta.rank(t, paths, soil_samples=4, backend="cpu")
        py_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(n):
            subprocess.run([exe, "rank", "hemisphere", "--paths", str(f), "--soil-samples", "4",
                            "--backend", "cpu"], cwd=REPO, check=True, capture_output=True)
        cli_s = time.perf_counter() - t0
    print(f"{n} rankings of 4 paths x 4 soil samples: hfta.rank {py_s:.2f} s "
          f"({1e3 * py_s / n:.1f} ms each), hfta rank {cli_s:.2f} s "
          f"({1e3 * cli_s / n:.1f} ms each): {cli_s / py_s:.1f}x")
    return cli_s / py_s


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", type=int, default=21)
    ap.add_argument("--ranks", type=int, default=100)
    ap.add_argument("--hfta", default=str(REPO / "target" / "release" / "hfta"))
    a = ap.parse_args()
    print(f"hfta {hfta.__version__} from {hfta.__file__}; load {os.getloadavg()[0]:.2f}")
    overhead(a.plans)
    ranks(a.ranks, a.hfta)


if __name__ == "__main__":
    main()
