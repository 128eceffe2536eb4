#!/usr/bin/env bash
# README Quick start, command 2: installs dependencies, checks that the README's two commands
# configure the same Release tests in either order, builds Release with warnings as errors, runs
# every test through ctest, then the reliability stages of docs/RELIABILITY.md:
#   readme-order  demo.sh's configure, then this script's, in a scratch folder: as many tests
#         registered as a plain configure of this script gives (configure only, seconds)
#   asan  the unit and CI-sized end-to-end tests built with AddressSanitizer + UBSan (-O2, no
#         recovery: any report fails the test)
#   fuzz  every libFuzzer target in fuzz/ (clang), each for a bounded time from its seed corpus
#   tsan  the tests labelled `tsan` from a ThreadSanitizer build (skipped when there are none)
# `.ci/run` calls exactly this script. The Release stage runs first so its failures show early.
# Every configure names every CMake option (scripts/cmake_options.sh), so a folder configured
# before, by demo.sh or by hand, cannot change what a stage builds; every ctest call fails when
# it finds no test, and each stage's test count is printed and listed in the final summary.
#
# Environment (defaults in brackets):
#   VINSM_BUILD_DIR [build]  VINSM_ASAN_DIR [build-asan]  VINSM_FUZZ_DIR [build-fuzz]
#   VINSM_TSAN_DIR [build-tsan]  VINSM_JOBS [nproc]
#   VINSM_STAGES [readme-order release asan fuzz tsan]  stages to run, in this order
#   VINSM_README_ORDER_DIR [build-readme-order]  scratch folder of the readme-order check
#   VINSM_ASAN_EXCLUDE [from scripts/asan_exclude.txt]  ctest -E regex of the tests the asan
#                      stage leaves out ('^$' runs every test)
#   VINSM_FUZZ_SECONDS [30]  run time of each fuzz target
#   VINSM_TSAN_TARGETS [auto]  targets built for the tsan stage; auto: every vinsm_add_test()
#                      target named (as T or T_TESTS) on a tests/*/CMakeLists.txt line that also
#                      names the label tsan
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/cmake_options.sh
build_dir=${VINSM_BUILD_DIR:-build}
asan_dir=${VINSM_ASAN_DIR:-build-asan}
fuzz_dir=${VINSM_FUZZ_DIR:-build-fuzz}
tsan_dir=${VINSM_TSAN_DIR:-build-tsan}
jobs=${VINSM_JOBS:-$(nproc)}
stages=${VINSM_STAGES:-readme-order release asan fuzz tsan}
readme_order_dir=${VINSM_README_ORDER_DIR:-build-readme-order}
fuzz_seconds=${VINSM_FUZZ_SECONDS:-30}
# The asan stage leaves out the long end-to-end flights listed in scripts/asan_exclude.txt (each
# with the shorter test that runs its code under ASan): ^(name|...)($| ), dots escaped (ctest
# names a parameterized test "NAME  # GetParam() = N").
asan_excluded_names() {  # one test name a line, comments and blank lines dropped
  sed -e 's/#.*//' -e 's/[[:space:]]//g' -e '/^$/d' scripts/asan_exclude.txt
}
asan_exclude=${VINSM_ASAN_EXCLUDE:-"^($(asan_excluded_names | sed 's/\./\\./g' | paste -sd '|'))(\$| )"}

# ---- phase timing -------------------------------------------------------------------------------
summary=()
phase_note=""  # set by a phase's command: appended to its summary line (the tests it ran)
phase() {  # phase NAME COMMAND...: runs COMMAND, records its wall time under NAME
  local name=$1 start=$SECONDS status=0
  shift
  echo "==== test.sh: $name"
  phase_note=""
  "$@" || status=$?
  summary+=("$(printf '%-22s %5d s  %s%s' "$name" $((SECONDS - start)) \
    "$([[ $status == 0 ]] && echo ok || echo "FAILED ($status)")" "${phase_note:+, $phase_note}")")
  return $status
}
# run_ctest BUILD_DIR ARGS...: ctest on BUILD_DIR, failing when it finds no test; prints and
# notes how many tests ran (from ctest's closing "... tests failed out of N" line).
run_ctest() {
  local dir=$1 log status=0 ran
  shift
  log="$dir/ctest-last.log"
  ctest --test-dir "$dir" --no-tests=error "$@" 2>&1 | tee "$log" || status=$?
  ran=$(sed -n 's/.* tests failed out of \([0-9]*\)$/\1/p' "$log" | tail -n 1)
  echo "==== test.sh: ${ran:-0} tests ran in $dir"
  phase_note="${ran:-0} tests"
  return $status
}
note() { summary+=("$(printf '%-22s %7s  %s' "$1" - "$2")"); }
print_summary() {
  echo "==== test.sh: phases (wall time)"
  printf '  %s\n' "${summary[@]}"
  echo "  total                  $SECONDS s"
}
trap print_summary EXIT
has_stage() { [[ " $stages " == *" $1 "* ]]; }

# ---- release: warnings as errors, every test --------------------------------------------------
release_configure() {  # release_configure BUILD_DIR
  vinsm_configure "$1" CMAKE_BUILD_TYPE=Release VINSM_WERROR=ON VINSM_BUILD_TESTS=ON \
    VINSM_BUILD_BENCHMARKS=ON VINSM_WITH_ROS=ON VINSM_SANITIZE= VINSM_FUZZ=OFF
}

# ---- readme-order: the README's two commands, in its order, register every Release test ------
# Configure only: before a build each test executable is one ctest entry (gtest_discover_tests
# lists a target's cases once it is built), so `ctest -N` counts the test executables the
# Release stage would build and run. demo.sh's configure, then this script's, in one folder,
# must register as many as this script's configure in a fresh folder.
registered_tests() {  # registered_tests BUILD_DIR: the "Total Tests: N" of ctest -N
  ctest --test-dir "$1" -N | sed -n 's/^Total Tests: \([0-9]*\)$/\1/p'
}
readme_order_check() {
  local readme="$readme_order_dir/demo-then-test" plain="$readme_order_dir/plain" n_readme n_plain
  local log="$readme_order_dir/configure.log"
  rm -rf "$readme_order_dir"
  mkdir -p "$readme_order_dir"
  # The configure output only matters when one fails.
  if ! { VINSM_BUILD_DIR="$readme" bash scripts/demo.sh --configure-only &&
    release_configure "$readme" && release_configure "$plain"; } > "$log" 2>&1; then
    cat "$log"
    return 1
  fi
  n_readme=$(registered_tests "$readme")
  n_plain=$(registered_tests "$plain")
  echo "test executables registered: demo.sh then test.sh ${n_readme:-0}, test.sh alone ${n_plain:-0}"
  phase_note="${n_readme:-0} = ${n_plain:-0} test executables"
  if [[ ${n_plain:-0} == 0 || ${n_readme:-0} != "${n_plain:-0}" ]]; then
    phase_note="${n_readme:-0} != ${n_plain:-0} test executables"
    echo "readme-order: after demo.sh's configure, test.sh's configure registers ${n_readme:-0}" \
      "test executables instead of ${n_plain:-0}: a cached option survives (scripts/cmake_options.sh)"
    return 1
  fi
  rm -rf "$readme_order_dir"
}

phase install-deps bash scripts/install-deps.sh
if has_stage readme-order; then
  phase readme-order readme_order_check
fi
if has_stage release; then
  phase release-configure release_configure "$build_dir"
  phase release-build cmake --build "$build_dir" -j "$jobs"
  phase release-tests run_ctest "$build_dir" --output-on-failure -j "$jobs"
fi

# ---- asan: AddressSanitizer + UndefinedBehaviorSanitizer ------------------------------------
# Warnings are the Release stage's job: GCC's -Wmaybe-uninitialized misfires on sanitizer
# instrumentation (std::regex in libstdc++), so this build does not use -Werror.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:check_initialization_order=1:strict_init_order=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# Eigen stops trusting glibc's 16-byte malloc alignment under ASan (__SANITIZE_ADDRESS__) and
# frees with its own aligned allocator, while Debian's Ceres, built without ASan, allocates
# with plain malloc: an Eigen matrix Ceres allocates and the test frees (GradientChecker's
# ProbeResults) is a heap-buffer-overflow report. Restoring the assumption keeps both sides on
# one allocator; it holds on glibc x86-64 without AVX alignment (EIGEN_MAX_ALIGN_BYTES 16).
asan_eigen="-DEIGEN_MALLOC_ALREADY_ALIGNED=1"
asan_flags="-fno-sanitize-recover=all -fno-sanitize-address-use-after-scope"
asan_tests() {  # every test but those excluded; a listed name that no test has fails the stage
  local listed found
  if [[ -z ${VINSM_ASAN_EXCLUDE:-} ]]; then
    listed=$(asan_excluded_names | wc -l)
    found=$(ctest --test-dir "$asan_dir" -N -R "$asan_exclude" | sed -n 's/^Total Tests: //p')
    if [[ $found != "$listed" ]]; then
      echo "scripts/asan_exclude.txt lists $listed tests but ${found:-0} are registered:" \
        "a listed test was renamed or removed"
      return 1
    fi
  fi
  run_ctest "$asan_dir" --output-on-failure -j "$jobs" -E "$asan_exclude"
}
if has_stage asan; then
  # -O2 -g1: line tables are all a report's stack needs; full -g and -O1 made the build and
  # the Eigen-heavy tests several times slower. No use-after-scope checks: together with UBSan
  # they made GCC 3.5x slower on Eigen-heavy files (src/config/importers.cpp 40 s -> 11.6 s,
  # docs/RELIABILITY.md) and the tests about 2x slower; heap, stack-overflow, leak and UB
  # checks stay.
  phase asan-configure vinsm_configure "$asan_dir" CMAKE_BUILD_TYPE=RelWithDebInfo \
    CMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1" \
    CMAKE_CXX_FLAGS="$asan_flags -Wno-maybe-uninitialized $asan_eigen" \
    VINSM_SANITIZE=address,undefined VINSM_WERROR=OFF VINSM_BUILD_TESTS=ON \
    VINSM_BUILD_BENCHMARKS=OFF VINSM_WITH_ROS=OFF VINSM_FUZZ=OFF
  phase asan-build cmake --build "$asan_dir" -j "$jobs"
  phase asan-tests asan_tests
fi

# ---- fuzz: libFuzzer targets, bounded time each ---------------------------------------------
# One target per core at a time: each still runs its full fuzz_seconds on a core of its own, and
# the stage takes ceil(targets / jobs) * fuzz_seconds instead of targets * fuzz_seconds.
fuzz_one() {
  local target=$1 bin="$fuzz_dir/bin" dict=()
  # The seed corpus in the repo is read only; new inputs go to a scratch corpus in the build.
  mkdir -p "$fuzz_dir/work/$target"
  [[ -f fuzz/dict/$target.dict ]] && dict=(-dict="fuzz/dict/$target.dict")
  "$bin/$target" -max_total_time="$fuzz_seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 "${dict[@]}" -artifact_prefix="$fuzz_dir/artifacts/$target-" \
    "$fuzz_dir/work/$target" "fuzz/corpus/$target" > "$fuzz_dir/$target.log" 2>&1
}
run_fuzzers() {
  local bin="$fuzz_dir/bin" failed=0 target ran=0 running=0
  local -a targets=()
  mkdir -p "$fuzz_dir/artifacts"
  for target in $(cd fuzz/corpus && ls); do
    if [[ ! -x $bin/$target ]]; then  # a corpus without its target in fuzz/CMakeLists.txt
      echo "-- $target: not built in this configuration, skipped"
      continue
    fi
    targets+=("$target")
    echo "-- $target: ${fuzz_seconds} s"
    rm -f "$fuzz_dir/$target.ok"
    (fuzz_one "$target" && touch "$fuzz_dir/$target.ok") &
    running=$((running + 1))
    if ((running >= jobs)); then
      wait -n || true
      running=$((running - 1))
    fi
  done
  wait
  for target in "${targets[@]}"; do
    ran=$((ran + 1))
    if [[ ! -f $fuzz_dir/$target.ok ]]; then
      tail -n 60 "$fuzz_dir/$target.log"
      echo "-- $target FAILED: reproduce with $bin/$target $fuzz_dir/artifacts/$target-*"
      failed=1
    fi
    echo "-- $target:"
    grep -E '^(Done|stat::number_of_executed_units)' "$fuzz_dir/$target.log" || true
  done
  echo "==== test.sh: $ran fuzz targets ran"
  phase_note="$ran fuzz targets"
  ((ran > 0)) || failed=1
  return $failed
}
if has_stage fuzz; then
  fuzz_rt=$(clang++ -print-file-name=libclang_rt.fuzzer-x86_64.a 2>/dev/null || true)
  if [[ $fuzz_seconds == 0 ]]; then
    note fuzz "skipped (VINSM_FUZZ_SECONDS=0)"
  elif ! command -v clang++ > /dev/null || [[ ! -f $fuzz_rt ]]; then
    note fuzz "SKIPPED: needs clang++ and libFuzzer (Debian: clang libclang-rt-14-dev)"
  else
    phase fuzz-configure vinsm_configure "$fuzz_dir" CMAKE_CXX_COMPILER=clang++ \
      CMAKE_BUILD_TYPE=RelWithDebInfo CMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
      VINSM_FUZZ=ON VINSM_SANITIZE= VINSM_WERROR=OFF VINSM_BUILD_TESTS=OFF \
      VINSM_BUILD_BENCHMARKS=OFF VINSM_WITH_ROS=OFF
    phase fuzz-build cmake --build "$fuzz_dir" -j "$jobs" --target vinsm_fuzzers
    phase fuzz-run run_fuzzers
  fi
fi

# ---- tsan: ThreadSanitizer, tests labelled tsan -------------------------------------------
# A concurrent test opts in with the ctest label `tsan`. Only the targets holding such tests are
# built (a full TSan build would not fit the CI budget).
tsan_test_targets() {  # test targets named on a line of their CMakeLists.txt with the label tsan
  local file target
  for file in $(grep -lw tsan tests/*/CMakeLists.txt 2>/dev/null); do
    for target in $(sed -n 's/^[[:space:]]*vinsm_add_test([[:space:]]*\([A-Za-z0-9_]*\).*/\1/p' \
        "$file"); do
      if grep -w tsan "$file" | grep -Eq "(^|[^A-Za-z0-9_])${target}(_TESTS)?([^A-Za-z0-9_]|\$)"; then
        echo "$target"
      fi
    done
  done
}
if has_stage tsan; then
  tsan_targets=${VINSM_TSAN_TARGETS:-$(tsan_test_targets | sort -u | tr '\n' ' ')}
  if [[ -z ${tsan_targets// /} ]]; then
    note tsan "skipped: no test is labelled tsan"
  else
    # -g1: line tables are all a report needs (10 % faster to build than -g).
    export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/scripts/tsan.supp}
    phase tsan-configure vinsm_configure "$tsan_dir" CMAKE_BUILD_TYPE=RelWithDebInfo \
      CMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" CMAKE_CXX_FLAGS="-Wno-maybe-uninitialized" \
      VINSM_SANITIZE=thread VINSM_WERROR=OFF VINSM_BUILD_TESTS=ON VINSM_BUILD_BENCHMARKS=OFF \
      VINSM_WITH_ROS=ON VINSM_FUZZ=OFF
    # shellcheck disable=SC2086  # one word per target
    phase tsan-build cmake --build "$tsan_dir" -j "$jobs" --target $tsan_targets
    phase tsan-tests run_ctest "$tsan_dir" --output-on-failure -j "$jobs" -L tsan
  fi
fi
