#!/usr/bin/env bash
# The Python module's check, run by .ci/run after `cargo test`: build the wheel with maturin
# (the build environment of `setup-system.sh --python`), install it into a fresh virtual
# environment with numpy, pytest and matplotlib from PyPI, and run python/tests there against
# the CLI binary `cargo test` built (the same dev profile as the wheel, so results compare bit
# for bit).
set -euo pipefail
cd "$(dirname "$0")/.."
build=/opt/hfta-pybuild
[[ -x $build/bin/maturin ]] || { echo "python-ci: no $build (bash scripts/setup-system.sh --python)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$build/bin/maturin" build --manifest-path python/Cargo.toml --strip --out "$work/dist"
python3 -m venv "$work/venv"
"$work/venv/bin/pip" install -q "$work"/dist/hfta-*.whl "pytest>=7" "matplotlib>=3.5"
export HFTA_BIN=${HFTA_BIN:-target/debug/hfta}
export HFTA_REQUIRE_PYTHON=1
"$work/venv/bin/python" -m pytest -q -p no:cacheprovider python/tests
