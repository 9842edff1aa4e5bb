#!/usr/bin/env bash
# Copies the shared protocol code (src/serial/) into the sketch folder, so the
# Arduino IDE finds it there (the IDE builds only what is in the sketch folder).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
for f in boram_protocol.c boram_protocol.h; do
  cp "$root/src/serial/$f" "$root/firmware_logger/$f"
done
