#!/usr/bin/env bash
# README Quick start, command 1: installs dependencies, builds, runs the main job: the simulator
# renders the `demo` scenario (3 asynchronous cameras: mono, stereo, RGB-D + IMU), the estimator
# runs on it (`vinsm run`: front ends, coordinator, sliding window), and its trajectory is
# evaluated against the simulator's ground truth.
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
"$vinsm" run --dataset "$out_dir" --out "$out_dir/run"
"$vinsm" eval --gt "$out_dir/mav0/state_groundtruth_estimate0/data.csv" \
  --est "$out_dir/run/trajectory.tum" --align posyaw --json "$out_dir/run/eval.json"
echo
echo "demo: dataset in $out_dir (rig.yaml, estimator.yaml, mav0/); estimate in $out_dir/run/"
echo "      (trajectory.tum, states.csv, summary.json, eval.json)"
