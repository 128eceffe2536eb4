#!/usr/bin/env bash
# README Quick start, command 1: installs dependencies, builds, runs the main job: the simulator
# renders the `demo` scenario (3 asynchronous cameras: mono, stereo, RGB-D + IMU), the estimator
# runs on it (`vinsm run`: front ends, coordinator, sliding window), its trajectory is evaluated
# against the simulator's ground truth, and a short table and plots show the result.
#   VINSM_BUILD_DIR  build folder (default: build)
#   VINSM_DEMO_OUT   output folder (default: out/demo)
# `demo.sh --configure-only` only configures the build folder (test.sh's readme-order check).
#
# The build shares build/ with scripts/test.sh's Release stage: both name every CMake option
# (scripts/cmake_options.sh), so neither inherits the other's cached choices, and both compile
# with the same flags (Release, warnings as errors, no sanitizer), so test.sh after the demo
# recompiles nothing the demo built. The demo only leaves the tests and benchmarks out.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/cmake_options.sh
build_dir=${VINSM_BUILD_DIR:-build}
out_dir=${VINSM_DEMO_OUT:-out/demo}
run_dir="$out_dir/run"
python=/usr/bin/python3  # Debian's, with python3-matplotlib (scripts/install-deps.sh)

demo_start=$(date +%s.%N)
phase_times=()
seconds_since() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.0f", b - a }'; }
# phase NAME COMMAND...: runs the command and records its wall time for the final line.
phase() {
  local name=$1
  shift
  echo "== demo: $name"
  local start
  start=$(date +%s.%N)
  "$@"
  phase_times+=("$name $(seconds_since "$start") s")
}

configure() {
  vinsm_configure "$build_dir" CMAKE_BUILD_TYPE=Release VINSM_WERROR=ON VINSM_BUILD_TESTS=OFF \
    VINSM_BUILD_BENCHMARKS=OFF VINSM_WITH_ROS=ON VINSM_SANITIZE= VINSM_FUZZ=OFF
}

build() {
  configure
  cmake --build "$build_dir" -j "$(nproc)" --target vinsm_cli
}

evaluate() {
  # The full APE/RPE report goes to eval.txt; the table below has the headline numbers.
  "$vinsm" eval --gt "$out_dir/mav0/state_groundtruth_estimate0/data.csv" \
    --est "$run_dir/trajectory.tum" --align posyaw --rpe-delta 1 --rpe-unit m \
    --json "$run_dir/eval.json" > "$run_dir/eval.txt"
  "$python" scripts/plot_demo.py "$out_dir" "$run_dir" > "$run_dir/table.txt"
}

if [[ ${1:-} == --configure-only ]]; then
  configure
  exit 0
elif (($#)); then
  echo "demo.sh: unknown argument '$1' (the only one is --configure-only)" >&2
  exit 2
fi

vinsm="$build_dir/bin/vinsm"
phase deps bash scripts/install-deps.sh
phase build build
phase sim "$vinsm" sim --scenario demo --out "$out_dir" --overwrite
phase run "$vinsm" run --dataset "$out_dir" --out "$run_dir"
phase eval+plots evaluate

echo
echo "== demo: result (against the simulator's ground truth)"
cat "$run_dir/table.txt"
echo
echo "plots:    $run_dir/trajectory.png (top view, height, errors over time)"
echo "          $run_dir/frames.png (features allocated per camera over time, frame decisions)"
echo "files:    $out_dir/ (rig.yaml, estimator.yaml, mav0/), $run_dir/ (trajectory.tum,"
echo "          imu_rate.tum, states.csv, frames.csv, summary.json, eval.json, eval.txt)"
phase_times+=("total $(seconds_since "$demo_start") s")
(IFS=,; echo "time:     ${phase_times[*]}" | sed 's/,/, /g')
