#!/usr/bin/env bash
# README Quick start, command 2: installs dependencies, builds Release with warnings as errors,
# runs every test through ctest. `.ci/run` calls exactly this script.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${VINSM_BUILD_DIR:-build}
jobs=${VINSM_JOBS:-$(nproc)}

bash scripts/install-deps.sh
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release -DVINSM_WERROR=ON
cmake --build "$build_dir" -j "$jobs"
ctest --test-dir "$build_dir" --output-on-failure -j "$jobs"
