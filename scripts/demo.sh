#!/usr/bin/env bash
# README Quick start, command 1: installs dependencies, builds, runs the main job available today:
# the simulator renders the `demo` scenario (3 asynchronous cameras: mono, stereo, RGB-D + IMU),
# then the front ends and the coordinator track it and report features per camera.
# (The estimator, `vinsm run`, arrives with the back-end issue; this script will then run it.)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${VINSM_BUILD_DIR:-build}
out_dir=${VINSM_DEMO_OUT:-out/demo}

bash scripts/install-deps.sh
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release -DVINSM_BUILD_TESTS=OFF \
  -DVINSM_BUILD_BENCHMARKS=OFF
cmake --build "$build_dir" -j "$(nproc)" --target vinsm_cli

vinsm="$build_dir/bin/vinsm"
"$vinsm" sim --scenario demo --out "$out_dir" --overwrite
"$vinsm" track --dataset "$out_dir" --out "$out_dir/track.json" --viz "$out_dir/track_images"
echo
echo "demo: dataset in $out_dir (rig.yaml, estimator.yaml, mav0/), per-frame report in"
echo "      $out_dir/track.json, track images in $out_dir/track_images/"
