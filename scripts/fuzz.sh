#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/*.cpp, cmake/fuzz.cmake) with clang into
# build-fuzz/ (or $BORAM_FUZZ_BUILD_DIR) and runs each for a bounded time
# under the address and undefined-behaviour sanitizers, starting from the
# committed seeds in fuzz/corpus/<target>/. Any crash, sanitizer report or
# property violation fails the script; the input is left in
# build-fuzz/artifacts/ (turn it into a test in tests/, docs/reliability.md).
#   BORAM_FUZZ_SECONDS  seconds per target (default 30)
#   BORAM_FUZZ_TARGETS  targets to run (default: all, e.g. "log_reader frame_decoder")
#   BORAM_FUZZ_JOBS     targets run at a time (default: the cores, nproc)
# Prints the executions per target as "fuzz TARGET executions N seconds S"
# on stdout, and keeps them in build-fuzz/fuzz-summary.txt (for
# docs/reliability.md).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${BORAM_FUZZ_BUILD_DIR:-$root/build-fuzz}
seconds=${BORAM_FUZZ_SECONDS:-30}

cmake -S "$root" -B "$build" -DBORAM_FUZZ=ON -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" >/dev/null
cmake --build "$build" --target boram_fuzz -j2

if [[ -n ${BORAM_FUZZ_TARGETS:-} ]]; then
  read -r -a targets <<<"$BORAM_FUZZ_TARGETS"
else
  targets=()
  for f in "$root"/fuzz/*.cpp; do targets+=("$(basename "$f" .cpp)"); done
fi

mkdir -p "$build/artifacts"
summary=$build/fuzz-summary.txt
: >"$summary"
# One target's run; its exit status goes to $build/status-TARGET.
fuzz_one() {
  local t=$1 seeds=$root/fuzz/corpus/$1 work=$build/corpus/$1 log=$build/fuzz-$1.log status=0
  mkdir -p "$work" "$seeds"  # new inputs go to work, the committed seeds stay as they are
  echo "== fuzz $t for ${seconds} s" >&2
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$build/fuzz/fuzz_$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=4096 \
    -error_exitcode=77 -print_final_stats=1 -artifact_prefix="$build/artifacts/$t-" \
    "$work" "$seeds" >"$log" 2>&1 || status=$?
  echo "$status" >"$build/status-$t"
}
# BORAM_FUZZ_JOBS targets at a time (default: one per core): each still runs
# its full BORAM_FUZZ_SECONDS on a core of its own.
jobs=${BORAM_FUZZ_JOBS:-$(nproc)}
((jobs >= 1)) || jobs=1
rm -f "$build"/status-*
running=0
for t in "${targets[@]}"; do
  if ((running >= jobs)); then
    wait -n
    running=$((running - 1))
  fi
  fuzz_one "$t" &
  running=$((running + 1))
done
wait
failed=()
for t in "${targets[@]}"; do
  log=$build/fuzz-$t.log
  status=$(cat "$build/status-$t")
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  echo "fuzz $t executions ${runs:-0} seconds $seconds" | tee -a "$summary"
  if ((status != 0)); then
    failed+=("$t")
    grep -E "property violated|ERROR:|runtime error|Test unit written" "$log" >&2 || tail -20 "$log" >&2
    echo "fuzz $t FAILED (exit $status); full output: $log" >&2
  fi
done
if ((${#failed[@]} > 0)); then
  echo "error: fuzzing found faults in: ${failed[*]}" >&2
  exit 1
fi
