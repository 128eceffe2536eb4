#!/usr/bin/env bash
# Soak run (issue 9, docs/BENCHMARKS.md "Soak"): a 10-minute simulated flight through the
# sequential pipeline (image decode, input guard, three front ends, coordinator, back end, IMU-rate
# output), sampling resident memory and the estimator's buffers (bench/bench_soak.cpp).
# The flight is ci_flight's rig and room with its 25.5 s loop repeated (yaw +70 deg per loop so
# the views differ); rendering it takes about 4 min and 1.4 GB, the run 10-20 min on 2 cores.
# Not part of CI.
# Usage: scripts/soak.sh
# Environment (defaults in brackets):
#   WORK [../soak-work]   scenario, dataset (cached: re-rendered only when the scenario or the
#                         duration changes), per mode soak_MODE.csv, summary_MODE.txt, time_MODE.txt
#   BUILD [build]         a Release build with bench_soak (VINSM_BUILD_BENCHMARKS)
#   DURATION [600]        flight length, s
#   SAMPLE_S [10]         sampling period, s of sensor time
#   MODES ["stream run"]  bench_soak modes to run (see bench/bench_soak.cpp)
set -euo pipefail
cd "$(dirname "$0")/.."
work=${WORK:-../soak-work}
build=${BUILD:-build}
duration=${DURATION:-600}
sample_s=${SAMPLE_S:-10}
# demo.sh configures build/ without benchmarks; test.sh's Release stage builds them.
if [[ ! -x $build/bin/bench_soak ]]; then
  echo "soak.sh: $build/bin/bench_soak not found: configure $build with" \
    "-DVINSM_BUILD_BENCHMARKS=ON and build bench_soak (VINSM_STAGES=release bash scripts/test.sh" \
    "does both)" >&2
  exit 2
fi
mkdir -p "$work"

# ci_flight up to its trajectory, the repeated loop, ci_flight's estimator settings.
write_scenario() {
  local loops
  loops=$(awk -v d="$duration" 'BEGIN { n = int((d - 4.0) / 25.5) + 1; print (n < 1 ? 1 : n) }')
  sed -n '1,/^trajectory:/p' config/scenarios/ci_flight.yaml | grep -v '^#' |
    sed -e 's/^name: ci_flight/name: soak_flight/' \
      -e 's/^description:.*/description: soak flight, ci_flight rig, the ci_flight loop repeated/'
  echo "  waypoints:"
  echo "    - [0.0, -2.0, -1.0, 0.4, 0]"
  echo "    - [1.5, -2.0, -1.0, 0.4, 0]"
  awk -v loops="$loops" 'BEGIN {
    n = split("4.0 -2.0 -1.0 1.5 20 0 0|7.0 0.0 0.5 1.7 90 3 -4|10.0 2.0 1.5 1.4 180 -3 4|" \
              "12.5 2.0 -1.5 1.6 270 4 3|15.0 -0.5 -2.0 1.3 330 -3 -3|17.5 -2.0 0.5 1.6 400 0 0|" \
              "20.5 0.5 2.0 1.2 330 4 0|23.5 2.2 0.0 1.8 250 -4 3|26.5 1.0 -2.2 1.5 160 0 -4|" \
              "29.5 -2.0 -1.0 1.5 90 0 0", w, "|")
    for (k = 0; k < loops; ++k) {
      for (i = (k == 0 ? 1 : 2); i <= n; ++i) {  # a loop starts where the previous one ended
        split(w[i], f, " ")
        printf "    - [%.1f, %s, %s, %s, %d, %s, %s]\n", f[1] + k * 25.5, f[2], f[3], f[4],
               f[5] + k * 70, f[6], f[7]
      }
    }
    split(w[n], f, " ")
    printf "    - [%.1f, %s, %s, %s, %d, 0, 0]\n", f[1] + (loops - 1) * 25.5 + 2.5, f[2], f[3],
           f[4], f[5] + (loops - 1) * 70
  }'
  sed -n '/^estimator:/,$p' config/scenarios/ci_flight.yaml
}

scenario=$work/soak_flight.yaml
data=$work/data
write_scenario > "$scenario"
if [[ -f $data/soak_flight.yaml ]] && cmp -s "$scenario" "$data/soak_flight.yaml" &&
  [[ $(cat "$data/duration" 2> /dev/null) == "$duration" ]]; then
  echo "soak: reusing $data"
else
  rm -rf "$data"
  "$build/bin/vinsm" sim --scenario "$scenario" --out "$data" --duration "$duration" --threads 2
  cp "$scenario" "$data/soak_flight.yaml"
  echo "$duration" > "$data/duration"
fi
# stream: the stages with outputs consumed (the memory criterion); run: RunVio, which keeps them.
for mode in ${MODES:-stream run}; do
  /usr/bin/time -v "$build/bin/bench_soak" "$mode" "$data" "$work/soak_$mode.csv" "$sample_s" \
    2> "$work/time_$mode.txt" | tee "$work/summary_$mode.txt"
  grep -E 'Maximum resident|Elapsed|User time|System time' "$work/time_$mode.txt"
done
