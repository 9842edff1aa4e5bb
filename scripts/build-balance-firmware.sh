#!/usr/bin/env bash
# Builds the balancing firmware (firmware_balance/) with a gains header made
# by `boram gains -o HEADER`, without touching the CMake build:
#   scripts/build-balance-firmware.sh HEADER OUTDIR [--scenario] [--mcu atmega168|atmega328p]
#     [--wiring l293d|tb6612] [--imu analog|mpu6050]
# writes OUTDIR/firmware_balance.elf and OUTDIR/firmware_balance.hex.
# --scenario: the variant that balances from its first step and makes the
# paper's section 10 reference step itself (for boram-simrig --apparatus
# balance). --mcu: the board's microcontroller; atmega168 (the Diecimila, the
# default) or atmega328p (an Uno or a Nano). --wiring: the board's pins and
# driver (src/onboard/boram_wiring.h): l293d (the paper's, the default) or
# tb6612 (an Uno with a TB6612FNG). --imu: the board's IMU; analog (the
# paper's ADXL203 and ADXRS300 on A1-A3, the default) or mpu6050 (an MPU-6050
# on the TWI, SDA A4, SCL A5: boram_mpu6050.h, -DBORAM_IMU_MPU6050). Needs Debian's gcc-avr, avr-libc,
# arduino-core-avr and arduino-mk (scripts/setup.sh installs them).
# Exit 1 with one `error:` line when the header is unusable or the build fails
# (the compiler's log follows that line).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
usage() {
  echo "usage: $0 HEADER OUTDIR [--scenario] [--mcu atmega168|atmega328p] [--wiring l293d|tb6612] [--imu analog|mpu6050]" >&2
  exit 2
}
(($# >= 2)) || usage
header=$1 outdir=$2
shift 2
scenario=0 mcu=atmega168 wiring=l293d imu=analog
while (($# > 0)); do
  case $1 in
    --scenario) scenario=1 ;;
    --mcu)
      (($# >= 2)) || usage
      mcu=$2
      shift
      ;;
    --wiring)
      (($# >= 2)) || usage
      wiring=$2
      shift
      ;;
    --imu)
      (($# >= 2)) || usage
      imu=$2
      shift
      ;;
    *) usage ;;
  esac
  shift
done

fail() {
  echo "error: $*" >&2
  exit 1
}

# The board tag and budgets of --mcu: its BORAM_MCU row of src/formats/boards.def,
# the one table of boards and AVRs (the CMake build reads the same row):
# BORAM_MCU(name, flash, ram, smallest_boot, sketch_flash, sketch_ram, tag, sub).
row=$(grep -F "BORAM_MCU(\"$mcu\"," "$root/src/formats/boards.def" | grep '^BORAM_MCU(' || true)
[[ -n $row ]] || fail "--mcu $mcu: unknown microcontroller (atmega168 or atmega328p)"
IFS=, read -r _ _ _ _ flash_limit ram_limit board_tag board_sub < <(
  sed -E 's/^BORAM_MCU\((.*)\)[[:space:]]*$/\1/; s/[" ]//g' <<<"$row")

case $wiring in
  l293d | tb6612) ;;
  *) fail "--wiring $wiring: unknown wiring (l293d or tb6612)" ;;
esac

case $imu in
  analog | mpu6050) ;;
  *) fail "--imu $imu: unknown IMU (analog or mpu6050)" ;;
esac

[[ -f $header && -r $header ]] || fail "$header: no such readable file"
# The layout the sketch includes (firmware_balance.ino refuses any other).
version=$(sed -n 's/^#define BORAM_GAINS_HEADER_VERSION \([0-9][0-9]*\).*/\1/p' "$header")
[[ -n $version ]] || fail "$header: not a boram gains header (no BORAM_GAINS_HEADER_VERSION line; make one with boram gains PARAMS... -o HEADER)"
[[ $version == 5 ]] || fail "$header: gains header layout $version, this firmware needs 5 (regenerate it with boram gains PARAMS... -o HEADER)"
for key in BORAM_TS_US BORAM_SUPPLY_V BORAM_K_X BORAM_K_THETA BORAM_K_X_DOT BORAM_K_THETA_DOT \
  BORAM_NBAR BORAM_K_X_INTEGRAL BORAM_K_U_PREV BORAM_KALMAN_Q_ANGLE BORAM_KALMAN_Q_GYRO \
  BORAM_KALMAN_R_ANGLE BORAM_DRIVE_THRESHOLD_V BORAM_ENCODER_CPR BORAM_ACCEL_V_PER_G \
  BORAM_ACCEL_ZERO_V BORAM_GYRO_V_PER_DEG_S BORAM_GYRO_NULL_V BORAM_MOTOR_LEFT_POLARITY \
  BORAM_MOTOR_RIGHT_POLARITY; do
  grep -q "^#define $key " "$header" || fail "$header: $key is missing (regenerate it with boram gains PARAMS... -o HEADER)"
done
for tool in avr-gcc avr-size avr-objcopy make; do
  command -v "$tool" >/dev/null || fail "$tool not found (install Debian's gcc-avr, binutils-avr, arduino-mk: scripts/setup.sh)"
done
arduino_dir=/usr/share/arduino
[[ -f $arduino_dir/Arduino.mk && -d $arduino_dir/hardware/arduino/avr/cores/arduino ]] ||
  fail "$arduino_dir: Arduino.mk or the Arduino core missing (install arduino-mk and arduino-core-avr: scripts/setup.sh)"

mkdir -p "$outdir" || fail "$outdir: cannot create the folder"
stage=$(mktemp -d "${TMPDIR:-/tmp}/boram-balance-XXXXXX")
trap 'rm -rf "$stage"' EXIT
cp "$root/firmware_balance/firmware_balance.ino" "$root/src/onboard/boram_kalman.c" \
  "$root/src/onboard/boram_kalman.h" "$root/src/onboard/boram_balance.c" \
  "$root/src/onboard/boram_balance.h" "$root/src/onboard/boram_protocol.c" \
  "$root/src/onboard/boram_protocol.h" "$root/src/onboard/boram_frame.c" \
  "$root/src/onboard/boram_frame.h" "$root/src/onboard/boram_board.h" \
  "$root/src/onboard/boram_wiring.h" "$stage/"
[[ $imu == analog ]] || cp "$root/src/onboard/boram_mpu6050.h" "$root/src/onboard/boram_mpu6050_setup.h" "$stage/"
cp "$header" "$stage/boram_gains.h"
cppflags="-DDECIMAL_DIG=17 -DBORAM_BAUD=250000UL"
[[ $wiring == l293d ]] || cppflags+=" -DBORAM_WIRING_TB6612"
[[ $imu == analog ]] || cppflags+=" -DBORAM_IMU_MPU6050"
if ((scenario)); then
  # As cmake/firmware_balance.cmake's firmware_balance_scenario_atmega168.
  cppflags+=" -DBORAM_SCENARIO -DBORAM_ARM_TIME_S=0.0f -DBORAM_REFERENCE_STEP_M=0.2f"
  cppflags+=" -DBORAM_REFERENCE_STEP_S=1.0f"
fi
{
  echo "ARDUINO_DIR = $arduino_dir"
  echo "BOARD_TAG = $board_tag"
  [[ -z $board_sub ]] || echo "BOARD_SUB = $board_sub"
  echo "TARGET = firmware_balance"
  echo "OBJDIR = obj"
  echo "ARDUINO_LIBS ="
  echo "CPPFLAGS += $cppflags"
  echo "CFLAGS += -Wextra -std=gnu99"
  echo "include $arduino_dir/Arduino.mk"
} >"$stage/Makefile"
unset MAKEFLAGS MFLAGS MAKELEVEL
if ! make -C "$stage" >"$stage/make.log" 2>&1; then
  echo "error: $header: the balancing firmware does not build for $mcu with this header; the compiler says:" >&2
  grep -E "error|Error" "$stage/make.log" | head -20 >&2 || true
  exit 1
fi
elf=$stage/obj/firmware_balance.elf
"$root/scripts/firmware-size.sh" "$elf" "$mcu" "$flash_limit" "$ram_limit" >"$stage/size.log" ||
  { cat "$stage/size.log" >&2; exit 1; }
# Written whole or not at all: each file goes in under a temporary name first.
cp "$elf" "$outdir/.firmware_balance.elf.tmp-$$"
avr-objcopy -O ihex -R .eeprom "$elf" "$outdir/.firmware_balance.hex.tmp-$$"
mv -f "$outdir/.firmware_balance.elf.tmp-$$" "$outdir/firmware_balance.elf"
mv -f "$outdir/.firmware_balance.hex.tmp-$$" "$outdir/firmware_balance.hex"
cat "$stage/size.log"
echo "wrote $outdir/firmware_balance.elf and $outdir/firmware_balance.hex"
