#!/bin/bash
# The re-ranking over every shipped truth world and the map itself, for SEEDS plan seeds: per
# seed, the drives of scripts/truth-worlds.sh learning the ground once without re-ranking (the
# one-shot drive) and once with `--replan auto`, the same plan and candidates; then per drive the
# wheel energy, time and outcome of both, and the summary the README quotes. Real time: about
# 15 minutes a seed with 2 drives per world.
#   scripts/replan-worlds.sh [HFTA_BINARY] [OUT_DIR] [SEEDS] [DRIVES]
# RESUME=1 keeps the worlds already driven in OUT_DIR (see scripts/truth-worlds.sh).
set -u
B=${1:-target/release/hfta}
OUT=${2:-replan-runs}
SEEDS=${3:-3}
N=${4:-2}
here=$(dirname "$0")
for s in $(seq 1 "$SEEDS"); do
  for mode in oneshot replan; do
    extra="--learn --seed $s"
    [[ $mode == replan ]] && extra="$extra --replan auto"
    echo "=== seed $s $mode $(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
    DRIVES=$N EXTRA="$extra" bash "$here/truth-worlds.sh" "$B" "$OUT/seed$s-$mode" > /dev/null
  done
done
python3 - "$OUT" "$SEEDS" <<'PY'
import json, pathlib, sys
out, seeds = pathlib.Path(sys.argv[1]), int(sys.argv[2])
def rows(d):
    got = {}
    for f in sorted(d.glob("*/validate.json")):
        for r in json.loads(f.read_text())["rows"]:
            got[(f.parent.name, r["name"])] = r
    return got
def ended(m):
    if not m:
        return None, None, "not driven"
    return m.get("energy_j"), m.get("time_s"), "reached" if m["reached"] else (m.get("why") or "not reached")
print("| seed | world | drive (rank) | one-shot: J, s, outcome | re-ranking: J, s, outcome | switches | energy |")
print("|---|---|---|---|---|---|---|")
n = better = same = worse = lost = map_switch = map_runs = 0
for s in range(1, seeds + 1):
    a, b = rows(out / f"seed{s}-oneshot"), rows(out / f"seed{s}-replan")
    for key in sorted(a, key=lambda k: (not k[0].startswith("map-"), k)):
        if key not in b:
            continue
        ra, rb = a[key], b[key]
        ea, ta, oa = ended(ra["executed"])
        eb, tb, ob = ended(rb["executed"])
        sw = ((rb["executed"] or {}).get("learning") or {}).get("switches", 0)
        n += 1
        if key[0].startswith("map-"):
            map_runs += 1
            map_switch += sw > 0
        if ob == "reached" and oa != "reached":
            better += 1
            verdict = "reached where one-shot did not"
        elif ob != "reached" and oa == "reached":
            lost += 1
            verdict = "failed where one-shot reached"
        elif ob == "reached" and ea and eb:
            d = eb / ea - 1
            verdict = f"{100*d:+.1f}%"
            if abs(d) <= 0.01 and sw == 0:
                same += 1
            elif d < 0:
                better += 1
            else:
                worse += 1
        else:
            verdict = "neither reached"
        fmt = lambda e, t, o: "-" if e is None else f"{e:.1f}, {t:.1f}, {o}"
        print(f"| {s} | {key[0]} | {key[1]} ({ra['rank']}) | {fmt(ea, ta, oa)} | {fmt(eb, tb, ob)} | {sw} | {verdict} |")
print()
print(f"{n} drives: re-ranking spent less energy or reached where one-shot did not on {better}, "
      f"the same within 1% without a switch on {same}, more on {worse}; failed where one-shot "
      f"reached on {lost}; switched on {map_switch} of {map_runs} drives on the map itself")
PY
