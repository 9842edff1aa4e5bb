#!/usr/bin/env bash
# Copies the shared C code (src/serial/) into the balancing sketch's folder, so
# the Arduino IDE finds it there (the IDE builds only what is in the sketch
# folder). tests/firmware_balance_test.cpp checks that the copies are current.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
for f in boram_kalman.c boram_kalman.h boram_balance.c boram_balance.h boram_protocol.c boram_protocol.h; do
  if [[ -f "$root/src/serial/$f" ]]; then
    cp "$root/src/serial/$f" "$root/firmware_balance/$f"
  fi
done
