#!/usr/bin/env bash
# Takes a firmware already built by another build tree of the same checkout
# (the sanitizer build reuses the release build's: an AVR image does not
# depend on the host's compiler flags). Refuses one older than any of its
# sources, so that a stale image is never tested.
# usage: firmware-copy.sh FROM_DIR DIR TARGET SOURCES...
set -euo pipefail
from=$1 dir=$2 target=$3
shift 3
elf=$from/obj/$target.elf
if [[ ! -f $elf ]]; then
  echo "error: $elf is missing: build $(dirname "$(dirname "$from")") first (BORAM_FIRMWARE_FROM)" >&2
  exit 1
fi
for source in "$@"; do
  if [[ $source -nt $elf ]]; then
    echo "error: $elf is older than $source: rebuild $(dirname "$(dirname "$from")") first (BORAM_FIRMWARE_FROM)" >&2
    exit 1
  fi
done
mkdir -p "$dir"
cp -a "$from/." "$dir/"
touch "$dir/obj/$target.elf"
