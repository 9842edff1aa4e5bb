#!/usr/bin/env bash
# The main job on the bundled data (datasets/boram-paper/, logs of the
# simulated robot with known truth): the whole loop of the BoRam paper.
#   1. fit drop-weight     -> J, tau_f            (paper section 6.1, Table 2)
#  1b. fit swing           -> the body's I and l from two swings (the paper took I from CAD)
#   2. fit back-emf        -> K measured from the back-emf of a dropped wheel
#   3. compare-pwm         -> the PWM frequency whose model predicts best (section 6.2)
#   4. fit torque-speed    -> the paper's eq. 26 per curve, for comparison
#   5. fit motor           -> K, R and the L293D's drive model of each wheel and direction,
#                             over every row of the forward run and its mirror image
#   6. validate            -> the model on the held-out validation run
#  6b. servo --compare     -> the model on the held-out position servo runs (section 8.1)
#   7. gains --lqi         -> the balancing firmware's header, with margins (section 8.2), the
#                             LQR with integral action on the wheel position
#   8. simulate            -> the section 10 scenario on the nonlinear plant, and on 200
#                             plants drawn within the fit's error bars
#  8b. simulate --feasibility -> on the hardware behind the logs: does any input within the
#                             supply survive the scenario (a trajectory-optimisation oracle),
#                             and which failed: the controller, the model or the physical limit
#  8c. simulate --perturbations --nonlinear-margins -> the header, and a design in the
#                             drive-on-body mechanics, on that hardware with its drives turning
#                             with the body: what a real robot has, each alone, over 20 seeds
#   9. the firmware        -> built from that header, run in simavr on the true hardware model,
#                             and its envelope there (the largest knock, shift and push it survives)
#  10. report              -> out/report/report.html, with the host loop's envelope
#                             and the verdict of 8b (which failed)
# Identified values go to out/identified.toml, layered after the hand-measured
# robot file; the header goes to out/boram_gains.h.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"
# Only what this job runs: the command line and the rig (the firmware it runs
# is built below from its own header); the tests are the test command's.
BORAM_BUILD_TARGETS="boram boram-simrig" "$root/scripts/build.sh"
boram=$root/build/boram
data=$root/datasets/boram-paper
out=$root/out
mkdir -p "$out"
rm -f "$out/identified.toml"
robot=$data/robot.toml
step() { printf '\n== %s\n' "$*"; }

step "1. boram fit drop-weight (J and tau_f)"
"$boram" fit drop-weight "$data/drop-weight.csv" --write-params "$out/identified.toml"

step "1b. boram fit swing (the body's I and l: the plain body, and 0.1 kg added at 0.1 m)"
# J from step 1: the drives turn against the swinging body.
"$boram" fit swing "$data/swing.csv" "$data/swing-added.csv" --params "$robot" \
  "$out/identified.toml" --write-params "$out/identified.toml"

step "2. boram fit back-emf (K from the back-emf, divider gain known to 0.5 %)"
"$boram" fit back-emf "$data/drop-weight-emf.csv" --divider-gain-stddev 0.00045 \
  --write-params "$out/identified.toml"

step "3. boram compare-pwm (which PWM frequency is the most linear)"
"$boram" compare-pwm "$data/torque-speed-3921.csv" "$data/torque-speed-31370.csv" \
  --params "$robot" "$out/identified.toml"
best=$("$boram" compare-pwm "$data/torque-speed-3921.csv" "$data/torque-speed-31370.csv" \
  --params "$robot" "$out/identified.toml" --json | sed -n 's/.*"recommended_pwm_hz":\([0-9]*\).*/\1/p')

step "4. boram fit torque-speed at ${best} Hz (the paper's eq. 26 per curve, v = duty x supply: a report)"
"$boram" fit torque-speed "$data/torque-speed-${best}.csv" --params "$robot" "$out/identified.toml"

step "5. boram fit motor at ${best} Hz (K, R and the L293D's drive of each wheel and direction, over every row)"
# The paper's run turns the wheels forward only; its mirror image (every
# step backward) gives each direction its own drop, dead band and gain.
motor_logs=("$data/torque-speed-${best}.csv")
if [[ -f "$data/torque-speed-${best}-backward.csv" ]]; then
  motor_logs+=("$data/torque-speed-${best}-backward.csv")
fi
"$boram" fit motor "${motor_logs[@]}" --params "$robot" "$out/identified.toml" --wheel both \
  --write-params "$out/identified.toml"

step "6. boram validate (the identified model on the held-out validation run)"
"$boram" validate "$data/validation.csv" --params "$robot" "$out/identified.toml" \
  -o "$out/validation.csv" --plot "$out/validation.svg"
step "6b. boram servo --compare (the identified model on the paper's two position servo runs)"
for run in servo-p2 servo-sisotool; do
  "$boram" servo "$robot" "$out/identified.toml" --compare "$data/$run.csv" \
    --plot "$out/$run.svg"
done

step "7. boram gains --lqi (model, discrete LQR with integral action on the wheel position, firmware header)"
# --lqi: the paper's LQR keeps the wheels about 0.7 m away after a shift of
# the centre of gravity, and on this hardware falls through the scenario's
# 0.1 rad shift, which a bounded input survives (8b); the integrator takes
# the offset out and keeps it up (docs/balancing.md, "Integral action").
lqr=(--lqi)
"$boram" gains "$robot" "$data/filter.toml" "$out/identified.toml" "${lqr[@]}" -o "$out/boram_gains.h"

step "8. boram simulate (the paper's section 10 scenario; 200 plants within the fit's error bars)"
if "$boram" simulate "$robot" "$out/identified.toml" "${lqr[@]}" -o "$out/closed_loop.csv" \
  --robustness 200; then
  verdict="stayed up"
else
  verdict="fell: the gains do not hold this robot through the scenario (report above)"
fi
step "8b. boram simulate --feasibility (on the hardware behind the logs: which failed, the controller, the model or the physical limit?)"
# The same gains on sim-hardware.toml (the truth), the oracle of
# docs/feasibility.md on that plant from the loop's state at the CG step, and
# the same LQR designed from the true values: the verdict names the culprit.
feasibility_out=$("$boram" simulate "$robot" "$out/identified.toml" "${lqr[@]}" \
  --plant "$data/sim-hardware.toml" --feasibility) || true
printf '%s\n' "$feasibility_out"
feasibility_verdict=$(printf '%s\n' "$feasibility_out" | sed -n 's/^Verdict: //p')
[[ -n "$feasibility_verdict" ]] || feasibility_verdict="none (simulate --feasibility failed, see above)"
# The paper's own loop, the LQR without the integrator, on the same plant:
# what 7's --lqi is for.
paper_loop=$("$boram" simulate "$robot" "$out/identified.toml" --plant "$data/sim-hardware.toml" \
  --feasibility 2>/dev/null | sed -n 's/^Verdict: //p') || true
[[ -n "$paper_loop" ]] || paper_loop="none (simulate --feasibility failed)"
printf 'without --lqi (the paper'"'"'s LQR): %s\n' "$paper_loop"

step "8c. the same header on the hardware with its drives turning with the body (docs/balancing.md)"
# The header is designed in the paper's mechanics, whose model spins the
# rotor and gears with the wheel; a real robot's turn with its body
# (datasets/boram-paper/drive-on-body.toml). Each perturbation a real robot
# has, alone, standing 10 s on the firmware's own control step over 20 noise
# seeds, the scenario over the same seeds, and the loop's nonlinear margins;
# then the same for gains designed in that mechanics (--model drive-on-body,
# with the attitude filter of filter-drive-on-body.toml).
dob=("$data/sim-hardware.toml" "$data/drive-on-body.toml")
"$boram" simulate "$robot" "$data/filter.toml" "$out/identified.toml" "${lqr[@]}" --plant "${dob[@]}" \
  --perturbations --nonlinear-margins 2>/dev/null | sed -n '/^Perturbations/,$p' || true
printf '\nwith --model drive-on-body and filter-drive-on-body.toml:\n'
"$boram" simulate "$robot" "$data/filter-drive-on-body.toml" "$out/identified.toml" "${lqr[@]}" \
  --model drive-on-body --plant "${dob[@]}" --perturbations --nonlinear-margins 2>/dev/null |
  sed -n '/^Perturbations/,$p' || true

step "9. the compiled firmware with that header, in simavr on the hardware behind the logs"
# The balancing firmware built from out/boram_gains.h (the scenario build:
# it makes the section 10 reference step itself) runs in boram-simrig against
# sim-hardware.toml, the simulated robot that made the bundled logs (the
# true K, R and switching L293D, not the identified model), through the
# same scenario. Exit 0: stayed up; 1: fell.
"$root/scripts/build-balance-firmware.sh" "$out/boram_gains.h" "$out/firmware" --scenario
if "$root/build/boram-simrig" --firmware "$out/firmware/firmware_balance.elf" \
  --plant "$data/sim-hardware.toml" --apparatus balance --trace "$out/firmware_trace.csv"; then
  firmware_verdict="stayed up"
else
  firmware_verdict="fell (the trace's last row is where)"
fi

step "9b. the same firmware's envelope in simavr (built without the reference step)"
# The largest tilt knock, centre-of-gravity shift and push the compiled
# firmware survives on the hardware model, each alone (as simulate --envelope
# and the report's envelope section do on the host).
"$root/scripts/build-balance-firmware.sh" "$out/boram_gains.h" "$out/firmware-plain"
"$root/build/boram-simrig" --firmware "$out/firmware-plain/firmware_balance.elf" \
  --plant "$data/sim-hardware.toml" --apparatus balance --envelope

step "10. boram report (one HTML page: figures, every value with its uncertainty, the verdict)"
"$boram" report "$robot" "$out/identified.toml" "$data/drop-weight.csv" \
  --firmware-trace "$out/firmware_trace.csv" \
  "$data/torque-speed-3921.csv" "$data/torque-speed-31370.csv" \
  "$data/torque-speed-31370-backward.csv" "$data/validation.csv" \
  "$data/swing.csv" "$data/swing-added.csv" \
  "${lqr[@]}" --robustness 200 --envelope --feasibility --plant "$data/sim-hardware.toml" \
  -o "$out/report"

printf '\nidentified values: %s\ngains header:      %s\nclosed loop:       %s (trace %s)\nfirmware, simavr:  %s (trace %s)\nreport:            %s\n' \
  "$out/identified.toml" "$out/boram_gains.h" "$verdict" "$out/closed_loop.csv" \
  "$firmware_verdict" "$out/firmware_trace.csv" "$out/report/report.html"
printf 'which failed:      %s\n' "$feasibility_verdict"
printf 'without --lqi:     %s\n' "$paper_loop"
