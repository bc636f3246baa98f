#!/bin/bash
# `hfta validate --truth` over every shipped truth world (terrains/truth/), one after another
# (the drives run in real time: about 3 minutes a mars-yard scenario, 4 a rough-field one),
# then the README's table from their validate.json files.
#   scripts/truth-worlds.sh [HFTA_BINARY] [OUT_DIR]
# DRIVES (default 8) and EXTRA (more validate options, e.g. --learn) in the environment change
# every run (scripts/learn-worlds.sh uses them); RESUME=1 skips the worlds whose validate.json
# is already in OUT_DIR (a run that was interrupted goes on where it stopped).
set -u
B=${1:-target/release/hfta}
OUT=${2:-truth-runs}
DRIVES=${DRIVES:-8}
EXTRA=${EXTRA:-}
RESUME=${RESUME:-0}
mkdir -p "$OUT"
done_already() { [[ $RESUME == 1 && -f "$OUT/$1/validate.json" ]]; }
for f in terrains/truth/*.toml; do
  s=$(basename "$f" .toml)
  done_already "$s" && continue
  case $(grep -m1 '^terrain' "$f") in
    *rough-field*) sg="--start 2,8 --goal 10,8" ;;
    *) sg="--start 0.5,1.5 --goal 5.5,1.5" ;;
  esac
  echo "=== $s $(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  "$B" validate --truth "$f" $sg $EXTRA --drive "$DRIVES" --out-dir "$OUT/$s" > "$OUT/$s.out" 2> "$OUT/$s.err" \
    || echo "$s: validate failed (see $OUT/$s.err)" >&2
done
# The map itself as the world, for the same pairs (the baseline rows).
for m in "mars-yard --start 0.5,1.5 --goal 5.5,1.5" "rough-field --start 2,8 --goal 10,8"; do
  name=map-${m%% *}
  done_already "$name" && continue
  echo "=== $name $(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  "$B" validate $m $EXTRA --drive "$DRIVES" --out-dir "$OUT/$name" > "$OUT/$name.out" 2> "$OUT/$name.err" \
    || echo "$name: validate failed (see $OUT/$name.err)" >&2
done
python3 - "$OUT" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
print("| world | chosen path: time s | energy J | slip m | path error m s | outcome | reached, energy driven/predicted (8 drives) | Spearman cost / energy |")
print("|---|---|---|---|---|---|---|---|")
files = sorted(out.glob("*/validate.json"), key=lambda f: (not f.parent.name.startswith("map-"), f.parent.name))
for f in files:
    r = json.loads(f.read_text())
    row = r["rows"][0]
    p, m = row["predicted"], row["executed"] or {}
    g = lambda k: m.get(k, float("nan"))
    ratios = [x["executed"]["energy_j"] / x["predicted"]["energy_j"]
              for x in r["rows"] if x["executed"] and x["executed"].get("energy_j")]
    rho = lambda v: "-" if v is None else f"{v:.3f}"
    ended = "reached" if m.get("reached") else "not reached"
    reached = sum(1 for x in r["rows"] if x["executed"] and x["executed"]["reached"])
    name = "the map itself" if r["truth"] is None else f.parent.name
    print(f"| {name} ({r['terrain']}) | {p['time_s']:.1f} / {g('time_s'):.1f} "
          f"| {p['energy_j']:.1f} / {g('energy_j'):.1f} | {p['slip_dist_m']:.2f} / {g('total_slip_m'):.2f} "
          f"| {p['path_error_ms']:.3f} / {g('path_error_ms'):.3f} | {p['outcome']} / {ended} "
          f"| {reached}/{len(r['rows'])}, {min(ratios):.2f}-{max(ratios):.2f} | {rho(r['spearman_cost'])} / {rho(r['spearman_energy'])} |")
PY
