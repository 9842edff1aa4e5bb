#!/usr/bin/env bash
# Builds the balancing sketch staged in DIR with Arduino.mk, after refusing a
# gains header that `boram gains PARAMS... --check` finds stale, then checks
# the ELF's flash and static RAM against the budgets.
# usage: firmware-balance-build.sh DIR TARGET FLASH_LIMIT RAM_LIMIT BORAM HEADER PARAMS...
set -euo pipefail
dir=$1 target=$2 flash_limit=$3 ram_limit=$4 boram=$5 header=$6
shift 6
if ! "$boram" gains "$@" --check "$header" 2>"$dir/check.log"; then
  echo "error: $header is stale for $* (regenerate it: boram gains $* -o $header)" >&2
  cat "$dir/check.log" >&2
  exit 1
fi
unset MAKEFLAGS MFLAGS MAKELEVEL
if ! make -C "$dir" >"$dir/make.log" 2>&1; then
  cat "$dir/make.log" >&2
  exit 1
fi
elf="$dir/obj/$target.elf"
read -r text data bss < <(avr-size -A "$elf" | awk '$1==".text"{t=$2} $1==".data"{d=$2} $1==".bss"{b=$2} END{print t+0, d+0, b+0}')
flash=$((text + data))
ram=$((data + bss))
echo "$(basename "$dir"): flash $flash of $flash_limit bytes, static RAM $ram of $ram_limit bytes"
if ((flash > flash_limit)); then
  echo "error: $elf: flash use $flash bytes exceeds the $flash_limit-byte budget" >&2
  exit 1
fi
if ((ram > ram_limit)); then
  echo "error: $elf: static RAM use $ram bytes exceeds the $ram_limit-byte budget" >&2
  exit 1
fi
