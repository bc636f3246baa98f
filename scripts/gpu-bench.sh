#!/usr/bin/env bash
# The GPU check on a machine with a real GPU, in two steps:
#
#   bash scripts/gpu-bench.sh prepare   # here (with cargo and the registry): build the release
#                                       # binary and the GPU agreement test, stripped, into
#                                       # .gpu-bench/ (git-ignored), with the Vulkan loader debs
#   bash scripts/gpu-bench.sh run       # there (no cargo, no network needed): the agreement
#                                       # tests, then `hfta bench --backend gpu --scaling-max
#                                       # 65536 --json` and the re-ranker's `bench --replan` on
#                                       # the card and the CPU; results under $OUT (gpu-out/)
#
# With the device tool: `run` with carry [".gpu-bench"] and timeout_s 600; it takes about five
# minutes on an H100 (an estimate: the re-ranking bench was never run on one). The figures:
# `$OUT/bench.json` (stage medians, rollouts/s of the scaling rows), `$OUT/agreement.txt` and
# `$OUT/replan-gpu.txt` beside `$OUT/replan-cpu.txt`.
set -euo pipefail
cd "$(dirname "$0")/.."
DIR=.gpu-bench

prepare() {
    mkdir -p "$DIR"
    cargo build --release
    strip -o "$DIR/hfta" target/release/hfta
    local test_bin
    test_bin=$(cargo test --release --test gpu_agreement --no-run --message-format=json 2>/dev/null |
        python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "gpu_agreement":
        print(m["executable"])')
    strip -o "$DIR/gpu_agreement" "$test_bin"
    # The Vulkan loader (the GPU machine brings the NVIDIA driver, not always the loader).
    mkdir -p "$DIR/deb" /tmp/amd64/partial
    local o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64'
    # shellcheck disable=SC2086
    apt-get $o update -qq && (cd "$DIR/deb" && apt-get $o download libvulkan1)
    du -sh "$DIR"
}

run() {
    local out=${OUT:-gpu-out}
    mkdir -p "$out"
    if ! ldconfig -p | grep -q libvulkan.so.1; then
        for f in "$DIR"/deb/*.deb; do dpkg -x "$f" /; done
        ldconfig
    fi
    local icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    [ -f "$icd" ] && export VK_DRIVER_FILES=$icd
    (nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv || true) | tee "$out/gpu.txt"
    # The agreement tests find terrains/ from the repository root.
    HFTA_REQUIRE_GPU=1 "$DIR/gpu_agreement" --test-threads 1 2>&1 | tee "$out/agreement.txt"
    "$DIR/hfta" bench --backend gpu --repeat "${REPEAT:-11}" --scaling-max "${SCALING_MAX:-65536}" \
        --json "$out/bench.json" 2>&1 |
        tee "$out/bench.txt"
    # The re-ranker's decision at hfta-512's scale on the card, beside the CPU's.
    for b in gpu cpu; do
        "$DIR/hfta" bench --replan --backend "$b" --repeat 5 2>&1 | tee "$out/replan-$b.txt"
    done
}

case "${1:-}" in
prepare) prepare ;;
run) run ;;
*)
    echo "usage: $0 prepare|run" >&2
    exit 2
    ;;
esac
