#!/usr/bin/env bash
# Builds a staged sketch folder with Arduino.mk (quietly; the log is shown on
# failure), then checks its size.
# usage: firmware-build.sh DIR MCU FLASH_LIMIT_BYTES RAM_LIMIT_BYTES
set -euo pipefail
dir=$1
unset MAKEFLAGS MFLAGS MAKELEVEL
if ! make -C "$dir" >"$dir/make.log" 2>&1; then
  cat "$dir/make.log" >&2
  exit 1
fi
exec "$(dirname "${BASH_SOURCE[0]}")/firmware-size.sh" "$dir/obj/firmware_logger.elf" "$2" "$3" "$4"
