"""Rank rover candidates across a real DEM under soil uncertainty and plot cost against energy.

    python examples/python/rank_dem.py                      # the Rocky Mountain NP tile
    python examples/python/rank_dem.py DEM.tif --start LON,LAT --goal LON,LAT --out fig.png

Needs the `hfta` module (README, "Python") and matplotlib. The default DEM is the 233 m SRTM tile
of Rocky Mountain National Park that `bash scripts/setup-system.sh --dems` fetches into
/opt/hfta-dems, with a 2.5 km leg up the Kawuneeche valley driven by the field-scale rover the
repository ships (rovers/husky.toml).
"""

import argparse
import pathlib
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import hfta  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]


def pair(text):
    x, y = (float(v) for v in text.split(","))
    return x, y


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dem", nargs="?", default="/opt/hfta-dems/rmnp-233m.tif")
    ap.add_argument("--start", type=pair, default=(-105.8713, 40.2312),
                    help="X,Y in the DEM's coordinates (lon,lat for a geographic DEM)")
    ap.add_argument("--goal", type=pair, default=(-105.8660, 40.2530))
    ap.add_argument("--rover", default=str(REPO / "rovers" / "husky.toml"))
    ap.add_argument("--candidates", type=int, default=512)
    ap.add_argument("--soil-samples", type=int, default=4)
    ap.add_argument("--out", default="rank_dem.png")
    a = ap.parse_args()

    t = hfta.Terrain.load(a.dem)
    print(f"{t!r}, {t.crs}")
    start, goal = t.to_local(*a.start), t.to_local(*a.goal)
    t0 = time.perf_counter()
    p = hfta.plan(t, start, goal, rover=a.rover, candidates=a.candidates,
                  soil_samples=a.soil_samples)
    wall = time.perf_counter() - t0
    r = p.ranking
    print(f"{len(r['name'])} candidates x {a.soil_samples} soil samples in {wall:.2f} s "
          f"({p.backend}); chosen {p.chosen['name']}")

    ok = r["p_fail"] < 1.0
    fig, ax = plt.subplots(figsize=(7, 5), dpi=120)
    sc = ax.scatter(r["energy_j"][ok] / 1e3, r["cost"][ok], c=r["p_fail"][ok], s=12,
                    cmap="viridis", vmin=0.0, vmax=1.0, label="candidates")
    if (~ok).any():
        ax.scatter(r["energy_j"][~ok] / 1e3, r["cost"][~ok], marker="x", c="tab:red", s=14,
                   label="failed in every sample")
    ax.scatter(r["energy_j"][:1] / 1e3, r["cost"][:1], marker="*", s=160, c="tab:orange",
               edgecolors="k", label=f"chosen ({r['name'][0]})")
    ax.set_xlabel("wheel energy, mean over soil samples (kJ)")
    ax.set_ylabel("HFTA cost (mean over soil samples)")
    ax.set_title(f"{t.name}: {len(r['name'])} candidates x {a.soil_samples} soil samples")
    fig.colorbar(sc, ax=ax, label="P(fail)")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
