#!/bin/bash
# `hfta validate --truth --learn` over every shipped truth world (terrains/truth/) and the map
# itself, one after another (real time), then the README's table "with learning": for the
# chosen path (and the other driven candidates), the rest of the drive after 2 m, executed
# beside its prediction under the learned soil and under the map's.
#   scripts/learn-worlds.sh [HFTA_BINARY] [OUT_DIR] [DRIVES]
set -u
B=${1:-target/release/hfta}
OUT=${2:-learn-runs}
N=${3:-2}
mkdir -p "$OUT"
run() { # name, args...
  local name=$1; shift
  echo "=== $name $(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  "$B" validate "$@" --learn --drive "$N" --out-dir "$OUT/$name" > "$OUT/$name.out" 2> "$OUT/$name.err" \
    || echo "$name: validate failed (see $OUT/$name.err)" >&2
}
for f in terrains/truth/*.toml; do
  case $(grep -m1 '^terrain' "$f") in
    *rough-field*) sg="--start 2,8 --goal 10,8" ;;
    *) sg="--start 0.5,1.5 --goal 5.5,1.5" ;;
  esac
  run "$(basename "$f" .toml)" --truth "$f" $sg
done
run map-mars-yard mars-yard --start 0.5,1.5 --goal 5.5,1.5
run map-rough-field rough-field --start 2,8 --goal 10,8
python3 - "$OUT" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
print("| world | drive (rank) | rest after m | executed s / J | learned s / J (off) | map s / J (off) | learnt |")
print("|---|---|---|---|---|---|---|")
files = sorted(out.glob("*/validate.json"), key=lambda f: (not f.parent.name.startswith("map-"), f.parent.name))
for f in files:
    r = json.loads(f.read_text())
    for row in r["rows"]:
        m = row["executed"] or {}
        l = m.get("learning") or {}
        o = l.get("rest")
        if not o:
            print(f"| {f.parent.name} | {row['name']} ({row['rank']}) | - | - | - | - | no prediction |")
            continue
        p = o["predicted"]
        pct = lambda g: "-" if g is None else f"{100*g:.1f}%"
        cls = max(l["estimate"]["classes"], key=lambda c: c["updates"])
        print(f"| {f.parent.name} | {row['name']} ({row['rank']}) | {p['at_travel_m']:.1f} | "
              f"{o['time_s']:.1f} / {o['energy_j']:.1f} | "
              f"{p['learned']['time_s']:.1f} / {p['learned']['energy_j']:.1f} ({pct(o['learned_time_gap'])} / {pct(o['learned_energy_gap'])}) | "
              f"{p['on_map']['time_s']:.1f} / {p['on_map']['energy_j']:.1f} ({pct(o['map_time_gap'])} / {pct(o['map_energy_gap'])}) | "
              f"{cls['class']} as {cls['likely']} ({100*cls['likely_share']:.0f}%) |")
PY
