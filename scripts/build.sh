#!/usr/bin/env bash
# Configures and builds boram into build/ (or $BORAM_BUILD_DIR). Extra
# arguments go to cmake's configure step. $BORAM_BUILD_TARGETS, when set,
# names the targets to build (space-separated); otherwise everything is built.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${BORAM_BUILD_DIR:-$root/build}
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
targets=()
for t in ${BORAM_BUILD_TARGETS:-}; do targets+=(--target "$t"); done
cmake --build "$build" -j2 ${targets[@]+"${targets[@]}"}
