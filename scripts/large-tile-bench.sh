#!/usr/bin/env bash
# The large-tile bench: an 8000 x 8000 GeoTIFF (1 m pixels, UTM 11N, tiled, Deflate with the
# floating-point predictor, smooth hills from a 200 x 200 grid upsampled by GDAL), then a 2 km
# plan on it at full resolution and at 2 m cells, with wall time and peak memory from GNU time.
#   scripts/large-tile-bench.sh [WORKDIR]     (default: target/large-tile)
# Needs gdal_translate (scripts/setup-system.sh --gdal), /usr/bin/time (Debian's `time`) and a
# release build (cargo build --release).
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-target/large-tile}
hfta=$PWD/target/release/hfta
[[ -x $hfta ]] || { echo "large-tile-bench: build first: cargo build --release" >&2; exit 2; }
command -v gdal_translate >/dev/null || { echo "large-tile-bench: no gdal_translate (scripts/setup-system.sh --gdal)" >&2; exit 2; }
[[ -x /usr/bin/time ]] || { echo "large-tile-bench: no /usr/bin/time (apt-get install time)" >&2; exit 2; }
mkdir -p "$work"
cd "$work"
if [[ ! -f tile.tif ]]; then
  python3 - <<'PY'
import math, random
random.seed(1)
n = 200
hills = [(random.uniform(0, n), random.uniform(0, n), random.uniform(5, 25), random.uniform(5, 30)) for _ in range(40)]
with open("coarse.asc", "w") as f:
    f.write(f"ncols {n}\nnrows {n}\nxllcorner 500000\nyllcorner 4000000\ncellsize 40\nNODATA_value -9999\n")
    for j in range(n):
        f.write(" ".join(f"{100 + sum(h * math.exp(-((i - x) ** 2 + (j - y) ** 2) / (2 * s * s)) for x, y, s, h in hills):.3f}" for i in range(n)) + "\n")
PY
  gdal_translate -q -of GTiff -ot Float32 -outsize 8000 8000 -r cubic -a_srs EPSG:32611 \
    -co TILED=YES -co COMPRESS=DEFLATE -co PREDICTOR=3 coarse.asc tile.tif
fi
printf 'name = "tile-2m"\ncell_m = 2.0\n[height.file]\npath = "tile.tif"\n[soil]\ndefault = "roams-sand"\n' > tile-2m.toml
echo "load: $(nproc) cores, $(cut -d' ' -f1-3 /proc/loadavg) load average"
printf '%-26s %10s %12s  %s\n' "terrain" "wall (s)" "peak (MB)" "stages"
for t in tile.tif tile-2m.toml; do
  /usr/bin/time -f '%e %M' -o time.txt "$hfta" plan "$t" --triage abs:0.3,0.6 \
    --start 2500,2500 --goal 4000,3800 --candidates 64 --out "plan-${t%%.*}.json" > out.txt 2>err.txt \
    || { echo "large-tile-bench: hfta plan $t failed:" >&2; cat err.txt >&2; exit 1; }
  read -r wall kb < time.txt
  printf '%-26s %10s %12d  %s\n' "$t" "$wall" $((kb / 1024)) "$(grep '^stages:' out.txt | sed 's/^stages: //')"
done
