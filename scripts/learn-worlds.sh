#!/bin/bash
# The runs of scripts/truth-worlds.sh (every shipped truth world and the map itself, real time)
# with the drives learning the ground, then the README's table "with learning": for each driven
# candidate, the rest of the drive after 2 m, executed beside its prediction under the learned
# soil (its posterior samples, and its posterior mean alone) and under the map's. MODE is what
# the drives add (default --learn; --replan auto for the re-ranking runs).
#   scripts/learn-worlds.sh [HFTA_BINARY] [OUT_DIR] [DRIVES] [MODE]
set -u
B=${1:-target/release/hfta}
OUT=${2:-learn-runs}
DRIVES=${3:-2} EXTRA=${4:---learn} bash "$(dirname "$0")/truth-worlds.sh" "$B" "$OUT" > /dev/null
python3 - "$OUT" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
print("| world | drive (rank) | rest after m | executed s / J | learned s / J (off) | posterior mean J (off) | map s / J (off) | learnt |")
print("|---|---|---|---|---|---|---|---|")
files = sorted(out.glob("*/validate.json"), key=lambda f: (not f.parent.name.startswith("map-"), f.parent.name))
for f in files:
    r = json.loads(f.read_text())
    for row in r["rows"]:
        m = row["executed"] or {}
        l = m.get("learning") or {}
        o = l.get("rest")
        if not o:
            print(f"| {f.parent.name} | {row['name']} ({row['rank']}) | - | - | - | - | - | no prediction |")
            continue
        p = o["predicted"]
        pct = lambda g: "-" if g is None else f"{100*g:.1f}%"
        mean_cell = lambda p, o: "-" if not p.get("learned_at_mean") else \
            f"{p['learned_at_mean']['energy_j']:.1f} ({pct(o.get('mean_energy_gap'))})"
        cls = max(l["estimate"]["classes"], key=lambda c: c["updates"])
        # A drive that failed on the way (validate keeps its metrics): the rest beside it.
        failed = "" if m.get("reached") else f"; did not reach, predicted {p['learned']['outcome']}"
        print(f"| {f.parent.name} | {row['name']} ({row['rank']}) | {p['at_travel_m']:.1f} | "
              f"{o['time_s']:.1f} / {o['energy_j']:.1f} | "
              f"{p['learned']['time_s']:.1f} / {p['learned']['energy_j']:.1f} ({pct(o['learned_time_gap'])} / {pct(o['learned_energy_gap'])}) | "
              f"{mean_cell(p, o)} | "
              f"{p['on_map']['time_s']:.1f} / {p['on_map']['energy_j']:.1f} ({pct(o['map_time_gap'])} / {pct(o['map_energy_gap'])}) | "
              f"{cls['class']} as {cls['likely']} ({100*cls['likely_share']:.0f}%), energy sigma x{cls.get('energy_noise_scale', 1.0):.2f}{failed} |")
PY
