#!/usr/bin/env bash
# Builds a sketch staged in DIR with Arduino.mk (quietly; the log is shown on
# failure), then checks the ELF's flash and static RAM against the budgets.
# With a gains check (the balancing firmware), it first refuses a header that
# `boram gains PARAMS... --check HEADER` finds stale.
# usage: firmware-build.sh DIR TARGET MCU FLASH_LIMIT RAM_LIMIT [BORAM HEADER PARAMS...]
set -euo pipefail
dir=$1 target=$2 mcu=$3 flash_limit=$4 ram_limit=$5
shift 5
if (($# > 0)); then
  boram=$1 header=$2
  shift 2
  if ! "$boram" gains "$@" --check "$header" 2>"$dir/check.log"; then
    echo "error: $header is stale for $* (regenerate it: boram gains $* -o $header)" >&2
    cat "$dir/check.log" >&2
    exit 1
  fi
fi
unset MAKEFLAGS MFLAGS MAKELEVEL
if ! make -C "$dir" >"$dir/make.log" 2>&1; then
  cat "$dir/make.log" >&2
  exit 1
fi
exec "$(dirname "${BASH_SOURCE[0]}")/firmware-size.sh" "$dir/obj/$target.elf" "$mcu" \
  "$flash_limit" "$ram_limit"
