#!/bin/bash
# What any re-ranker could have saved: for every shipped truth world and SEEDS plan seeds, the
# plan's 64 candidates (as `hfta validate` plans them) rolled out on the map and on the truth
# world's ground (`hfta rank --truth`, the ground as it is, which no plan knows), then per seed
# the energy of the path the map ranks first and of the worst the map ranks as reaching, each
# on the truth ground, beside the truth's own best by cost and by energy. In seconds, not real
# time: the rollouts are the batch evaluator's (the truth rollout of a candidate is what the
# simulated robot then drives, within a few per cent).
#   scripts/oracle-worlds.sh [HFTA_BINARY] [OUT_DIR] [SEEDS]
set -eu
B=${1:-target/release/hfta}
OUT=${2:-oracle-runs}
SEEDS=${3:-3}
mkdir -p "$OUT"
for f in terrains/truth/*.toml; do
  w=$(basename "$f" .toml)
  case $(grep -m1 '^terrain' "$f") in
    *rough-field*) map=rough-field; sg="--start 2,8 --goal 10,8" ;;
    *) map=mars-yard; sg="--start 0.5,1.5 --goal 5.5,1.5" ;;
  esac
  for s in $(seq 1 "$SEEDS"); do
    "$B" path "$map" --rover p3at $sg --candidates 64 --seed "$s" --smooth --out "$OUT/$w-$s-paths.json" > /dev/null
    "$B" rank "$map" --rover p3at --paths "$OUT/$w-$s-paths.json" --out "$OUT/$w-$s-map.json" > /dev/null 2>&1
    "$B" rank "$map" --rover p3at --paths "$OUT/$w-$s-paths.json" --truth "$f" --out "$OUT/$w-$s-truth.json" > /dev/null 2>&1
  done
done
python3 - "$OUT" "$SEEDS" terrains/truth/*.toml <<'PY'
import json, pathlib, sys
out, seeds, files = pathlib.Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
print("| world | seed | drive (map rank) | on the truth: J | truth's best by cost: J | truth's least J | saving open to a re-ranker |")
print("|---|---|---|---|---|---|---|")
opens = []
for f in files:
    w = pathlib.Path(f).stem
    for s in range(1, seeds + 1):
        m = json.loads((out / f"{w}-{s}-map.json").read_text())["ranking"]
        t = {r["name"]: r for r in json.loads((out / f"{w}-{s}-truth.json").read_text())["ranking"]}
        reached = [r for r in t.values() if r["outcome"] == "reached"]
        best = min(reached, key=lambda r: r["cost_mean"])
        least = min(reached, key=lambda r: r["energy_j"])
        worst = [r for r in m if r["outcome"] == "reached"][-1]
        for drive in (m[0], worst):
            d = t[drive["name"]]
            e = d["energy_j"] if d["outcome"] == "reached" else None
            save = None if e is None else (e - best["energy_j"]) / e
            opens.append((drive is m[0], save))
            print(f"| {w} | {s} | {drive['name']} ({drive['rank']}) | "
                  + (f"{e:.1f}" if e is not None else d["outcome"])
                  + f" | {best['name']} {best['energy_j']:.1f} | {least['name']} {least['energy_j']:.1f} | "
                  + ("reach" if save is None else f"{100 * save:+.1f}%") + " |")
for first, label in ((True, "chosen"), (False, "worst reaching")):
    v = [x for f, x in opens if f == first]
    big = sum(1 for x in v if x is None or x > 0.01)
    print(f"\n{label}: {big} of {len(v)} drives have more than 1% to save (or a goal to reach) by the truth's best-by-cost candidate", end="")
print()
PY
