#!/usr/bin/env bash
# Prints an AVR ELF's flash and static RAM use and fails beyond the limits.
# usage: firmware-size.sh ELF MCU FLASH_LIMIT_BYTES RAM_LIMIT_BYTES
set -euo pipefail
elf=$1 mcu=$2 flash_limit=$3 ram_limit=$4
read -r text data bss < <(avr-size -A "$elf" | awk '$1==".text"{t=$2} $1==".data"{d=$2} $1==".bss"{b=$2} END{print t+0, d+0, b+0}')
flash=$((text + data))
ram=$((data + bss))
echo "$(basename "$elf") ($mcu): flash $flash of $flash_limit bytes, static RAM $ram of $ram_limit bytes"
if ((flash > flash_limit)); then
  echo "error: $elf: flash use $flash bytes exceeds the $flash_limit-byte budget" >&2
  exit 1
fi
if ((ram > ram_limit)); then
  echo "error: $elf: static RAM use $ram bytes exceeds the $ram_limit-byte budget" >&2
  exit 1
fi
