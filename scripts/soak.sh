#!/usr/bin/env bash
# Soak run (issues 9 and 23, docs/BENCHMARKS.md "Soak"): a 10-minute simulated flight through the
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
#   MODES ["stream run"]  bench_soak modes to run (stream, run, realtime: bench/bench_soak.cpp;
#                         realtime plays the flight at sensor rate, 10 min for 10 min), and `node`:
#                         vinsm_node on a private roscore fed by `rosbag play` of the flight's bag
#                         (ROS 1; node RSS sampled every SAMPLE_S s of wall time, both odometry
#                         topics recorded and evaluated), files node.csv, summary_node.txt
#   PLAY_RATE [1]         node mode: `rosbag play -r`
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
  rm -rf "$data" "$data.bag"
  "$build/bin/vinsm" sim --scenario "$scenario" --out "$data" --duration "$duration" --threads 2 \
    --bag "$data.bag"
  cp "$scenario" "$data/soak_flight.yaml"
  echo "$duration" > "$data/duration"
fi
# node: vinsm_node as a robot runs it. Each process gets its own session so that stopping it
# stops its children (roscore starts rosmaster and rosout).
node_soak() {
  local node=$build/lib/vinsm_ros/vinsm_node rate=${PLAY_RATE:-1} ros=$work/ros port
  [[ -x $node ]] || { echo "soak.sh: $node not built (VINSM_WITH_ROS)" >&2; return 2; }
  command -v roscore > /dev/null || { echo "soak.sh: roscore not on PATH" >&2; return 2; }
  rm -rf "$ros" && mkdir -p "$ros"
  port=$((11400 + RANDOM % 500))
  export ROS_MASTER_URI=http://localhost:$port ROS_HOME=$ros ROS_LOG_DIR=$ros/log
  local pids=()
  stop_all() {
    local p
    for p in "${pids[@]}"; do kill -INT -- "-$p" 2> /dev/null || true; done
    sleep 3
    for p in "${pids[@]}"; do kill -KILL -- "-$p" 2> /dev/null || true; done
  }
  trap stop_all EXIT
  setsid roscore -p "$port" > "$ros/roscore.log" 2>&1 &
  pids+=($!)
  for _ in $(seq 50); do rosparam list > /dev/null 2>&1 && break; sleep 0.2; done
  setsid "$node" _rig:="$data/rig.yaml" _config:="$data/estimator.yaml" __name:=vinsm_node \
    > "$work/node.log" 2>&1 &
  local node_pid=$!
  pids+=("$node_pid")
  setsid rosbag record -O "$work/node_odometry.bag" /vinsm_node/odometry \
    /vinsm_node/imu_odometry > "$ros/record.log" 2>&1 &
  local record_pid=$!
  pids+=("$record_pid")
  sleep 3
  setsid rosbag play -q -r "$rate" "$data.bag" > "$ros/play.log" 2>&1 &
  local play_pid=$!
  local start=$SECONDS
  echo "wall_s,rss_mb" > "$work/node.csv"
  while kill -0 "$play_pid" 2> /dev/null; do
    awk -v t=$((SECONDS - start)) '/^VmRSS:/ { printf "%d,%.1f\n", t, $2 / 1024 }' \
      "/proc/$node_pid/status" >> "$work/node.csv" || true
    sleep "$sample_s"
  done
  sleep 3  # the node's last outputs reach the recorder
  kill -INT -- "-$node_pid" "-$record_pid" 2> /dev/null || true
  wait "$node_pid" "$record_pid" 2> /dev/null || true
  stop_all
  trap - EXIT
  {
    echo "node soak: rosbag play -r $rate of $data.bag, wall $((SECONDS - start)) s"
    awk -F, -v r="$rate" 'NR > 1 { t[NR] = $1; m[NR] = $2; n = NR }
      NR > 1 && !at2 && $1 * r >= 120 { at2 = $2; t2 = $1 * r }
      END { if (!at2) { at2 = m[2]; t2 = t[2] * r }
            printf "node RSS at %.0f s of flight %.1f MB, at %.0f s %.1f MB (%+.1f %%)\n",
                   t2, at2, t[n] * r, m[n], 100 * (m[n] - at2) / at2 }' "$work/node.csv"
    grep -E "module .*frames to the back end|dropped|queue|overload" "$work/node.log" | tail -n 20
    for topic in odometry imu_odometry; do
      echo "ATE (posyaw) /vinsm_node/$topic:"
      "$build/bin/vinsm" eval --gt "$data/mav0/state_groundtruth_estimate0/data.csv" \
        --est "$work/node_odometry.bag:/vinsm_node/$topic" --align posyaw 2>&1 |
        grep -iE "ape|rmse|max|poses" | head -n 4
    done
  } | tee "$work/summary_node.txt"
}

# stream: the stages with outputs consumed (the memory criterion); run: RunVio, which keeps them.
for mode in ${MODES:-stream run}; do
  if [[ $mode == node ]]; then
    node_soak
    continue
  fi
  /usr/bin/time -v "$build/bin/bench_soak" "$mode" "$data" "$work/soak_$mode.csv" "$sample_s" \
    2> "$work/time_$mode.txt" | tee "$work/summary_$mode.txt"
  grep -E 'Maximum resident|Elapsed|User time|System time' "$work/time_$mode.txt"
done
