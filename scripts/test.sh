#!/usr/bin/env bash
# The test command: installs what is missing, builds, runs every test through
# CTest, then builds and runs the whole suite again under the address and
# undefined-behaviour sanitizers, then fuzzes each reader for a bounded time
# (scripts/fuzz.sh; BORAM_FUZZ_SECONDS per target, default 30).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"

echo "== release build and tests" >&2
BORAM_BUILD_DIR=$root/build "$root/scripts/build.sh" -DBORAM_WERROR=ON
ctest --test-dir "$root/build" -j2 --output-on-failure

echo "== sanitizer build (address, undefined) and tests" >&2
BORAM_BUILD_DIR=$root/build-asan "$root/scripts/build.sh" -DBORAM_SANITIZE=ON \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" -DBORAM_WERROR=ON
ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  BORAM_SANITIZED=1 ctest --test-dir "$root/build-asan" -j2 --output-on-failure

echo "== fuzzing (libFuzzer, address, undefined)" >&2
"$root/scripts/fuzz.sh"
