#!/usr/bin/env bash
# Whole-run benchmarks of the estimator (issue 8, docs/BENCHMARKS.md "Reproducing"):
#   table1  accuracy on the paper's scenarios (failure_recovery, wall_inspection, mixed_types,
#           vent_pipe): all cameras (proposed; without feature allocation), each camera alone,
#           and the same with frame priority off; every seed of SEEDS
#   euroc   real EuRoC motion (../shared/data/euroc_motion/*): euroc_stereo, euroc_async and
#           euroc_3cam (front stereo + top and down mono, asynchronous); every seed of EUROC_SEEDS
#   timing  per-stage cost at 640x480 (timing_3cam): 1, 2 and 3 cameras sequentially, and 3
#           cameras in --realtime (frames dropped for overload, IMU-rate output latency), with
#           and without deferred solves (--solve-every-frame)
#   init    time to the first pose (issue 19): wall_inspection every seed of SEEDS, euroc_async on
#           every sequence of EUROC_MOTION and mixed_types (first seed of EUROC_SEEDS / SEEDS),
#           and the real euroc_micro images at rest (../shared/data/euroc_micro), stereo and cam0
#           alone (config/euroc/rig_mono_cam0.yaml) against its documented rest pose. 12 min
#           (735 s) on the 2-core machine with its 7 datasets cached (the euroc stage's
#           euroc_async renders are reused), plus 7.5 min to render them the first time
#           (measured 2026-12-25 while another build loaded the machine).
# Usage: scripts/benchmark.sh [table1] [euroc] [timing] [init]   (no stage: the first three)
# Every run is sequential (one process at a time); the simulator renders with --threads 2.
# Datasets are cached in WORK/data by scenario + sequence + seed + duration and never re-rendered
# (delete the folder to force it); runs are always redone. Afterwards scripts/bench_table.py
# writes WORK/benchmarks.md from every stage run so far in WORK and, with UPDATE_DOC=1, replaces
# the block between <!-- bench:begin --> and <!-- bench:end --> in docs/BENCHMARKS.md.
#
# Environment (defaults in brackets):
#   SEEDS ["1 2 3"; QUICK: "1"]   simulator seeds of table1 and timing (timing uses the first)
#   EUROC_SEEDS [$SEEDS]          seeds of the euroc stage
#   QUICK [0]                     1: cut every dataset to DURATION seconds (a test of the script)
#   DURATION [QUICK: 8, else the whole flight / sequence]
#   WORK [../bench-work]          datasets, runs and tables (outside the repository)
#   VINSM [build/bin/vinsm]       the vinsm binary (a Release build)
#   EUROC_MOTION [../shared/data/euroc_motion]
#   EUROC_MICRO [../shared/data/euroc_micro]   real images at rest (init stage)
#   RPE_DELTA [1]                 RPE pair distance in metres of path (evo semantics, all pairs)
#   TIMING_CASES ["front:150 front,down:300 front,top,down:300 front,top,down:450"]
#                                 cameras:FN (coordinator.total_features) of the timing runs
#   UPDATE_DOC [1; QUICK: 0]      replace the marked block in docs/BENCHMARKS.md
#   MIN_FREE_GB [15]              refuse to render with less free disk space in WORK
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)

quick=${QUICK:-0}
if [[ $quick == 1 ]]; then
  seeds=${SEEDS:-1}
  duration=${DURATION:-8}
  update_doc=${UPDATE_DOC:-0}
else
  seeds=${SEEDS:-1 2 3}
  duration=${DURATION:-}
  update_doc=${UPDATE_DOC:-1}
fi
euroc_seeds=${EUROC_SEEDS:-$seeds}
work=${WORK:-$repo/../bench-work}
vinsm=${VINSM:-$repo/build/bin/vinsm}
euroc_motion=${EUROC_MOTION:-$repo/../shared/data/euroc_motion}
euroc_micro=${EUROC_MICRO:-$repo/../shared/data/euroc_micro}
rpe_delta=${RPE_DELTA:-1}
min_free_gb=${MIN_FREE_GB:-15}
timing_cases=${TIMING_CASES:-front:150 front,down:300 front,top,down:300 front,top,down:450}
command_line="scripts/benchmark.sh $*"
for v in QUICK SEEDS EUROC_SEEDS DURATION RPE_DELTA TIMING_CASES; do
  [[ -n ${!v:-} ]] && command_line="$v=\"${!v}\" $command_line"
done

stages=("$@")
[[ ${#stages[@]} -eq 0 ]] && stages=(table1 euroc timing)
for s in "${stages[@]}"; do
  case $s in
    table1 | euroc | timing | init) ;;
    *)
      echo "benchmark.sh: unknown stage '$s' (expected table1, euroc, timing or init)" >&2
      exit 2
      ;;
  esac
done
if [[ ! -x $vinsm ]]; then
  echo "benchmark.sh: $vinsm not found; build it first (cmake --build build --target vinsm_cli)" \
    "or set VINSM" >&2
  exit 2
fi
work=$(realpath -m "$work")
if [[ $work == "$repo" || $work == "$repo"/* ]]; then
  echo "benchmark.sh: WORK=$work is inside the repository; choose a folder outside it" >&2
  exit 2
fi
mkdir -p "$work/data" "$work/runs"

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

# dataset SCENARIO SEED [MOTION_DIR]: prints the cached dataset folder, rendering it if needed.
dataset() {
  local scenario=$1 seed=$2 motion=${3:-}
  local key=$scenario
  [[ -n $motion ]] && key+="_$(basename "$motion")"
  key+="_s${seed}_d${duration:-full}"
  local dir=$work/data/$key
  if [[ ! -f $dir/.bench_complete ]]; then
    # A full EuRoC sequence with four rendered images per step is several GB.
    local free_gb
    free_gb=$(df -Pk "$work/data" | awk 'NR == 2 { printf "%d", $4 / 1048576 }')
    if ((free_gb < min_free_gb)); then
      echo "benchmark.sh: only $free_gb GB free in $work/data (MIN_FREE_GB=$min_free_gb);" \
        "not rendering $key" >&2
      exit 1
    fi
    local args=(sim --scenario "$scenario" --out "$dir" --seed "$seed" --threads 2 --overwrite)
    [[ -n $duration ]] && args+=(--duration "$duration")
    [[ -n $motion ]] && args+=(--motion "$motion")
    echo "  render $key" >&2
    local start
    start=$(now)
    if ! "$vinsm" "${args[@]}" >"$work/data/$key.log" 2>&1; then
      echo "benchmark.sh: rendering $key failed, see $work/data/$key.log" >&2
      exit 1
    fi
    elapsed "$start" >"$dir/.render_s"
    echo "vinsm ${args[*]}" >"$dir/.bench_complete"
  fi
  echo "$dir"
}

# run STAGE MANIFEST ROW DATASET OUT [vinsm run options...]: one estimator run plus its
# evaluation; ROW is "group<TAB>scenario<TAB>seed<TAB>variant" for the manifest.
run() {
  local manifest=$1 row=$2 data=$3 out=$4
  shift 4
  rm -rf "$out"
  mkdir -p "$out"
  local start status=0
  start=$(now)
  "$vinsm" run --dataset "$data" --out "$out" --quiet "$@" >"$out/run.log" 2>&1 || status=$?
  local wall
  wall=$(elapsed "$start")
  local eval_status=0
  if [[ -s $out/trajectory.tum ]]; then
    "$vinsm" eval --gt "$data/mav0/state_groundtruth_estimate0/data.csv" \
      --est "$out/trajectory.tum" --align posyaw --rpe-delta "$rpe_delta" --rpe-unit m \
      --rpe-all-pairs --json "$out/eval.json" >"$out/eval.log" 2>&1 || eval_status=$?
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$row" "$data" "$out" "$wall" "$status" \
    "$eval_status" "$*" >>"$manifest"
  echo "    $(tr '\t' ' ' <<<"$row"): ${wall} s (exit $status)" >&2
}

# begin_stage NAME: a fresh manifest and the stage's metadata (machine, commit, command).
begin_stage() {
  local name=$1
  manifest=$work/manifest_$name.tsv
  printf 'group\tscenario\tseed\tvariant\tdataset\tout\twall_s\texit\teval_exit\toptions\n' \
    >"$manifest"
  local commit dirty=""
  commit=$(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo unknown)
  [[ -n $(git -C "$repo" status --porcelain --untracked-files=no 2>/dev/null) ]] &&
    dirty=" (plus uncommitted changes)"
  local build_type
  build_type=$(sed -n 's/^CMAKE_BUILD_TYPE:[A-Z]*=//p' "$(dirname "$vinsm")/../CMakeCache.txt" \
    2>/dev/null || true)
  {
    echo "stage=$name"
    echo "date=$(date -u '+%Y-%m-%d %H:%M UTC')"
    echo "commit=$commit$dirty"
    echo "command=$command_line"
    echo "nproc=$(nproc)"
    echo "cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1)"
    echo "memory=$(awk '/MemTotal/ { printf "%.1f GiB", $2 / 1048576 }' /proc/meminfo)"
    # shellcheck source=/dev/null
    echo "os=$(. /etc/os-release && echo "$PRETTY_NAME"), $(uname -r)"
    echo "build=${build_type:-unknown}"
    echo "load=$(cut -d' ' -f1-3 /proc/loadavg)"
    echo "seeds=$seeds"
    echo "euroc_seeds=$euroc_seeds"
    echo "duration=${duration:-full}"
    echo "rpe_delta=$rpe_delta"
  } >"$work/meta_$name.txt"
  stage_start=$(now)
  echo "== $name" >&2
}

end_stage() {
  echo "stage_wall_s=$(elapsed "$stage_start")" >>"$work/meta_$1.txt"
  echo "load_end=$(cut -d' ' -f1-3 /proc/loadavg)" >>"$work/meta_$1.txt"
}

stage_table1() {
  begin_stage table1
  local scenario seed data out
  for scenario in failure_recovery wall_inspection mixed_types vent_pipe; do
    for seed in $seeds; do
      data=$(dataset "$scenario" "$seed")
      out=$work/runs/table1/$scenario/s$seed
      local tab=$'\t'
      local row="table1$tab$scenario$tab$seed"
      run "$manifest" "$row${tab}multi" "$data" "$out/multi"
      run "$manifest" "$row${tab}multi_noalloc" "$data" "$out/multi_noalloc" --no-allocation
      run "$manifest" "$row${tab}multi_noprio" "$data" "$out/multi_noprio" --no-priority
      run "$manifest" "$row${tab}multi_noalloc_noprio" "$data" "$out/multi_noalloc_noprio" \
        --no-allocation --no-priority
      local cam
      for cam in front top down; do
        run "$manifest" "$row$tab$cam" "$data" "$out/$cam" --cameras "$cam"
      done
    done
  done
  end_stage table1
}

stage_euroc() {
  if [[ ! -d $euroc_motion ]]; then
    echo "== euroc: skipped: $euroc_motion not found (the shared EuRoC motion data is optional;" \
      "set EUROC_MOTION)" >&2
    return 0
  fi
  begin_stage euroc
  local seq scenario seed data tab=$'\t'
  for seq in "$euroc_motion"/*/; do
    seq=${seq%/}
    [[ -d $seq/mav0/imu0 && -d $seq/mav0/state_groundtruth_estimate0 ]] || continue
    for scenario in euroc_stereo euroc_async euroc_3cam; do
      for seed in $euroc_seeds; do
        data=$(dataset "$scenario" "$seed" "$seq")
        run "$manifest" "euroc$tab$(basename "$seq")$tab$seed$tab$scenario" "$data" \
          "$work/runs/euroc/$(basename "$seq")/$scenario/s$seed"
      done
    done
  done
  end_stage euroc
}

stage_timing() {
  begin_stage timing
  local seed=${seeds%% *} tab=$'\t'
  local data
  data=$(dataset timing_3cam "$seed")
  local case cams fn config out
  for case in $timing_cases; do
    cams=${case%%:*}
    fn=${case##*:}
    out=$work/runs/timing/${cams//,/_}_fn$fn
    mkdir -p "$work/runs/timing"
    config=$work/runs/timing/estimator_fn$fn.yaml
    sed "s/^\(  total_features:\).*/\1 $fn/" "$data/estimator.yaml" >"$config"
    grep -q "^  total_features: $fn\$" "$config" || {
      echo "benchmark.sh: could not set total_features in $config" >&2
      exit 1
    }
    run "$manifest" "timing${tab}timing_3cam$tab$seed${tab}seq:$cams:$fn" "$data" "$out" \
      --cameras "$cams" --config "$config"
  done
  run "$manifest" "timing${tab}timing_3cam$tab$seed${tab}rt:front,top,down:300" "$data" \
    "$work/runs/timing/realtime_3cam_fn300" --realtime
  run "$manifest" "timing${tab}timing_3cam$tab$seed${tab}rt-every:front,top,down:300" "$data" \
    "$work/runs/timing/realtime_every_3cam_fn300" --realtime --solve-every-frame
  end_stage timing
}

# micro_dataset: prints WORK/data/euroc_micro_rest, the euroc_micro clip (symbolic links to its
# sensor folders) plus a ground truth at its documented rest pose (../shared/README.md: the
# vehicle moves under 2 mm), one row per IMU sample of the image span, for vinsm eval.
micro_dataset() {
  local dir=$work/data/euroc_micro_rest
  if [[ ! -f $dir/.bench_complete ]]; then
    rm -rf "$dir"
    mkdir -p "$dir/mav0/state_groundtruth_estimate0"
    local f
    for f in "$euroc_micro"/mav0/*; do
      [[ $(basename "$f") == state_groundtruth_estimate0 ]] && continue
      ln -s "$(realpath "$f")" "$dir/mav0/$(basename "$f")"
    done
    local first last
    first=$(awk -F, '!/^#/ && NF { print $1; exit }' "$euroc_micro/mav0/cam0/data.csv")
    last=$(awk -F, '!/^#/ && NF { t = $1 } END { print t }' "$euroc_micro/mav0/cam0/data.csv")
    {
      echo "#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w [],q_x [],q_y [],q_z []"
      awk -F, -v first="$first" -v last="$last" '!/^#/ && NF && $1 >= first && $1 <= last {
        print $1 ",0.8789,2.1834,0.9484,0.0694,-0.8242,-0.1069,-0.5517" }' \
        "$euroc_micro/mav0/imu0/data.csv"
    } >"$dir/mav0/state_groundtruth_estimate0/data.csv"
    echo "euroc_micro at rest: links to $euroc_micro, rest-pose ground truth" >"$dir/.bench_complete"
  fi
  echo "$dir"
}

stage_init() {
  begin_stage init
  local seed data seq tab=$'\t'
  local first_seed=${seeds%% *} euroc_seed=${euroc_seeds%% *}
  for seed in $seeds; do
    data=$(dataset wall_inspection "$seed")
    run "$manifest" "init${tab}wall_inspection$tab$seed${tab}all cameras" "$data" \
      "$work/runs/init/wall_inspection/s$seed"
  done
  data=$(dataset mixed_types "$first_seed")
  run "$manifest" "init${tab}mixed_types$tab$first_seed${tab}all cameras" "$data" \
    "$work/runs/init/mixed_types/s$first_seed"
  if [[ -d $euroc_motion ]]; then
    for seq in "$euroc_motion"/*/; do
      seq=${seq%/}
      [[ -d $seq/mav0/imu0 && -d $seq/mav0/state_groundtruth_estimate0 ]] || continue
      data=$(dataset euroc_async "$euroc_seed" "$seq")
      run "$manifest" "init${tab}euroc_async $(basename "$seq")$tab$euroc_seed${tab}cam0, cam1" \
        "$data" "$work/runs/init/euroc_async/$(basename "$seq")/s$euroc_seed"
    done
  else
    echo "  euroc_async skipped: $euroc_motion not found (set EUROC_MOTION)" >&2
  fi
  if [[ -d $euroc_micro/mav0/cam0 ]]; then
    data=$(micro_dataset)
    run "$manifest" "init${tab}euroc_micro$tab-${tab}stereo" "$data" \
      "$work/runs/init/euroc_micro/stereo" --config "$repo/config/euroc/estimator.yaml"
    run "$manifest" "init${tab}euroc_micro$tab-${tab}cam0 mono" "$data" \
      "$work/runs/init/euroc_micro/mono_cam0" --config "$repo/config/euroc/estimator.yaml" \
      --rig "$repo/config/euroc/rig_mono_cam0.yaml"
  else
    echo "  euroc_micro skipped: $euroc_micro not found (set EUROC_MICRO)" >&2
  fi
  end_stage init
}

for s in "${stages[@]}"; do "stage_$s"; done

if ! compgen -G "$work/manifest_*.tsv" >/dev/null; then
  echo "benchmark.sh: no stage has results in $work yet; no table written" >&2
  exit 0
fi
table_args=(--work "$work" --out "$work/benchmarks.md")
[[ $update_doc == 1 ]] && table_args+=(--doc "$repo/docs/BENCHMARKS.md")
/usr/bin/python3 "$repo/scripts/bench_table.py" "${table_args[@]}"
echo "benchmark.sh: tables in $work/benchmarks.md" >&2
