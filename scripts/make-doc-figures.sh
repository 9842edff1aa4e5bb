#!/usr/bin/env bash
# Regenerates docs/figures/: one figure of each kind from `boram synth` logs
# of the paper's robot, and a screenshot of the report. Needs build/boram,
# gnuplot and chromium.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
boram=${BORAM:-$root/build/boram}
robot=$root/datasets/boram-paper/robot.toml
out=$root/docs/figures
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$out"
"$boram" synth "$root/experiments/drop-weight.toml" --plant "$robot" -o "$tmp/drop.csv" >/dev/null
"$boram" synth "$root/experiments/torque-speed-31370.toml" --plant "$robot" -o "$tmp/ts-31370.csv" >/dev/null
"$boram" synth "$root/experiments/torque-speed-3921.toml" --plant "$robot" -o "$tmp/ts-3921.csv" >/dev/null
"$boram" gains "$robot" --plot "$out/gains.svg" >/dev/null
"$boram" fit drop-weight "$tmp/drop.csv" --plot "$out/drop-weight.png" >/dev/null
"$boram" fit torque-speed "$tmp/ts-31370.csv" "$tmp/ts-3921.csv" --params "$robot" \
  --plot "$out/torque-speed.png" >/dev/null
"$boram" compare-pwm "$tmp/ts-31370.csv" "$tmp/ts-3921.csv" --params "$robot" \
  --plot "$out/compare-pwm.png" >/dev/null
# The drive model on the bundled hardware logs (datasets/boram-paper/), with K
# measured from the back-emf as in scripts/run-paper.sh.
data=$root/datasets/boram-paper
"$boram" fit drop-weight "$data/drop-weight.csv" --write-params "$tmp/identified.toml" >/dev/null
"$boram" fit back-emf "$data/drop-weight-emf.csv" --divider-gain-stddev 0.00045 \
  --write-params "$tmp/identified.toml" >/dev/null
for f in 31370 3921; do
  "$boram" fit motor "$data/torque-speed-$f.csv" --params "$robot" "$tmp/identified.toml" \
    --plot "$out/fit-motor-$f.png" >/dev/null
done
"$boram" fit swing "$data/swing.csv" "$data/swing-added.csv" --params "$robot" \
  "$tmp/identified.toml" --plot "$out/swing.png" >/dev/null
"$boram" servo "$robot" --controller zpk:7.2686:-0.9733,0.9038:0.71,-0.98 \
  --plot "$out/servo.png" >/dev/null
# The paper's values against the bundled proportional servo run on the hardware.
"$boram" servo "$robot" --compare "$data/servo-p2.csv" --plot "$out/servo-compare.png" \
  >/dev/null 2>&1
"$boram" simulate "$robot" --plot "$out/simulate.png" >/dev/null
"$boram" kalman "$root/datasets/boram-paper/imu.csv" --plot "$out/kalman.png" >/dev/null 2>&1
"$boram" report "$robot" "$tmp/drop.csv" "$tmp/ts-31370.csv" "$tmp/ts-3921.csv" -o "$tmp/report" 2>/dev/null
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$tmp/profile" --hide-scrollbars --window-size=1000,1300 \
  --screenshot="$out/report-screenshot.png" "file://$tmp/report/report.html" 2>/dev/null
ls -la "$out"
