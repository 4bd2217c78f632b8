#!/usr/bin/env bash
# Runs one libFuzzer target (or all of them, one after the other) for SECONDS each:
#   scripts/fuzz.sh TARGET SECONDS      TARGET: ply obj png16 image npy results_csv bop_scene
#   scripts/fuzz.sh all SECONDS                 ycb_pose similarity_json
# Configures and builds ${GRCPOSE_FUZZ_BUILD_DIR:-build-fuzz} with clang-16 (GRCPOSE_BUILD_FUZZ,
# ASan + UBSan) when needed, copies fuzz/corpus/TARGET to BUILD/fuzz-work/TARGET/corpus (the
# committed seeds stay untouched), runs there with one worker and writes crash artifacts to
# BUILD/fuzz-work/TARGET/artifacts/. Extra libFuzzer flags: GRCPOSE_FUZZ_FLAGS. Prints the number
# of executions per target (also in BUILD/fuzz-work/TARGET/execs) and exits 1 on a finding.
set -euo pipefail

if [ $# -ne 2 ]; then
  sed -n '2,9p' "$0" >&2
  exit 2
fi
target=$1
seconds=$2
root=$(cd "$(dirname "$0")/.." && pwd)
build=${GRCPOSE_FUZZ_BUILD_DIR:-$root/build-fuzz}
all_targets=(ply obj png16 image npy results_csv bop_scene ycb_pose similarity_json)
if [ "$target" = all ]; then
  targets=("${all_targets[@]}")
else
  targets=("$target")
fi

if [ ! -f "$build/CMakeCache.txt" ]; then
  launcher=()
  if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
  CC=${CC:-clang-16} CXX=${CXX:-clang++-16} cmake -S "$root" -B "$build" \
    -DCMAKE_BUILD_TYPE=Release -DGRCPOSE_BUILD_FUZZ=ON -DGRCPOSE_BUILD_TESTS=OFF \
    -DGRCPOSE_BUILD_BENCH=OFF "${launcher[@]}"
fi
build_targets=()
for t in "${targets[@]}"; do build_targets+=("fuzz_$t"); done
cmake --build "$build" -j "${GRCPOSE_JOBS:-$(nproc)}" --target "${build_targets[@]}"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$root/fuzz/lsan.supp:print_suppressions=0}
status=0
total=0
for t in "${targets[@]}"; do
  work=$build/fuzz-work/$t
  rm -rf "$work/corpus"
  mkdir -p "$work/corpus" "$work/artifacts"
  cp -r "$root/fuzz/corpus/$t/." "$work/corpus/"
  log=$work/fuzz.log
  set +e
  # shellcheck disable=SC2086
  (cd "$work" && "$build/fuzz/fuzz_$t" -max_total_time="$seconds" -timeout=30 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$work/artifacts/" ${GRCPOSE_FUZZ_FLAGS:-} corpus) \
    >"$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  if [ -z "$execs" ]; then  # killed before the final stats: the last status line
    execs=$(sed -n 's/^#\([0-9][0-9]*\).*/\1/p' "$log" | tail -1)
  fi
  execs=${execs:-0}
  echo "$execs" >"$work/execs"
  total=$((total + execs))
  if [ $rc -ne 0 ]; then
    status=1
    echo "fuzz_$t: FINDING (exit $rc) after $execs executions; see $log and $work/artifacts/"
    grep -m1 -E 'ERROR: |runtime error|deadly signal|uncaught exception|terminate called' "$log" || true
  else
    echo "fuzz_$t: $execs executions in ${seconds} s, no finding"
  fi
done
echo "total executions: $total"
exit $status
