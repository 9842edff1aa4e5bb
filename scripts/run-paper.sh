#!/usr/bin/env bash
# The main job on the bundled data: the paper's robot, from its parameter file
# to the balancing firmware's gains header (out/boram_gains.h).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"
"$root/scripts/build.sh"
mkdir -p "$root/out"
"$root/build/boram" gains "$root/datasets/boram-paper/robot.toml" -o "$root/out/boram_gains.h"
echo "wrote $root/out/boram_gains.h" >&2
