#!/usr/bin/env bash
# The test command: installs what is missing, builds, runs every test through
# CTest, then builds and runs the suite again under the address and
# undefined-behaviour sanitizers (all but the slowest repeats, below),
# then fuzzes each reader for a bounded time
# (scripts/fuzz.sh; BORAM_FUZZ_SECONDS per target, default 30).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"

echo "== release build and tests" >&2
# BORAM_REQUIRE_SIMULATED_BOARD: a missing AVR toolchain, Arduino core or
# simavr fails the build rather than leaving their tests out.
BORAM_BUILD_DIR=$root/build "$root/scripts/build.sh" -DBORAM_WERROR=ON \
  -DBORAM_REQUIRE_SIMULATED_BOARD=ON
# The soak runs 10 firmware minutes here (750 000 rows; 30 when run by
# itself: docs/reliability.md, "Soak").
BORAM_SOAK_MINUTES=${BORAM_SOAK_MINUTES:-10} ctest --test-dir "$root/build" -j2 --output-on-failure

echo "== sanitizer build (address, undefined) and tests" >&2
# The AVR images do not depend on the host's flags: the sanitizer build takes
# the release build's (BORAM_FIRMWARE_FROM, cmake/arduino.cmake) instead of
# compiling the same firmwares again.
BORAM_BUILD_DIR=$root/build-asan "$root/scripts/build.sh" -DBORAM_SANITIZE=ON \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" -DBORAM_WERROR=ON -DBORAM_REQUIRE_SIMULATED_BOARD=ON \
  -DBORAM_FIRMWARE_FROM="$root/build"
# Every test runs under the sanitizers but these, the slowest there (25-310 s
# each, about 39 CPU minutes together): each repeats, on other data or at
# other sizes, a whole fit or oracle solve that the tests named beside it
# already run under the sanitizers, so they add time and little code (the
# feasibility verdict's text and JSON, and the physical limit's bisection,
# run under them in no other test). The release run above has them all.
release_only=(
  ComparePwmRuleCli.ReportAndComparePwmRecommendTheSameFrequency              # ComparePwmCli.*, ReportCli.*
  ComparePwmCli.RecommendsTheFrequencyWhoseSlopesAgree                        # ...AStepInsideTheDeadBandIsEvidenceNotARefusal
  ComparePwmValidationCli.RecommendsTheFrequencyWhoseModelPredictsItsHeldOutStepsBest  # ...AValidationLogIsHeldOutForItsFrequency
  Datasets.ComparePwmRecommendsThePapersFrequency                             # ComparePwmCli.*
  DropWeightFrictionChoice.CoulombPlantKeepsCoulomb                           # ...ViscousPlantChoosesViscous
  DropWeightBrakingDetection.ClampBrakingInThePullIsNamed                     # ...ClampDiodesOnAConnectedMotorAreNamed
  FitDropWeightCli.RecoversTheTruthForEitherWheelAndDirection                 # FitDropWeightCli.* (the rest)
  FitDropWeightCli.FlagsOverrideTheLogsMassAndRadius
  FitDropWeightCli.WritesItsOwnFileThatLayersOverTheRobotFile
  Servo.TheDesignMeetsItsSpecFromNoFrictionToTwiceTheIdentified              # ...AnUnreachableSpecIsRefusedWithWhatIsReachable
  Feasibility.PhysicalLimitGrowsWithTheSupply                                 # ...SmallShiftIsFeasible..., ...ShiftPastTheStallLimitIsInfeasible
  Feasibility.TheLqrsEnvelopeIsWithinThePhysicalLimit                         # the same bisection
  Feasibility.TiltAndCgShiftAreOneProblemAndPushesWork                        # ...TheOraclesTrajectoryHoldsTheSwitchingPlant...
  FeasibilityCli.AStandingLoopSurvives                                        # Feasibility.* (the oracle's solves)
  FeasibilityCli.TheBundledHardwareFallsForWantOfAController                  # Feasibility.*: 260 s here, 34 times its release time
  FeasibilityCli.TheReportNamesWhatFailed                                     # the same verdict, and ReportCli.*
  InputIntegrityCli.TheReportFitsEachPwmFrequencyAsItsOwnDrive                # ReportCli.ShowsTheMotorAndDriveAndTheValidation
  SimrigWiring.TheTb6612LoggerTorqueSpeedRunGivesThePlantsKAndR               # ...TheTb6612BalancingFirmwareStaysUp..., CaptureSimrig.TorqueSpeedFit...
  GearEfficiencyOnThePlant.RecoversEta07                                      # ...RecoversEta085, the same lift and fits
  GearEfficiencyOnThePlant.RecoversALosslessGear
  CrossChecks.TwoWeightsAgreeOnTheBundledHardwareAndADragOnTheStringIsFound  # ...TheDifferenceIsInStandardDeviationsOfTheDifference
  GearLossDropWeight.TwoMassesFitTheSameEquivalentJ                           # GearEfficiencyOnThePlant.RecoversEta085
  InterruptedWrite.FitTorqueSpeedWritingANewParameterFile                     # ...FitDropWeightUpdatingAnExistingParameterFile
  TorqueSpeedOnThePlant.AFastMotorStartedFromRestIsFittedAndATurningOneRefused  # TorqueSpeed.AStepAtTheLogsFirstRowMustStartFromRest, FitMotorCli.AFastMotorOnTheFastDecayGetsItsOwnKRAndL
  MotorModelFit.FindsAStrongMotorBehindALargeDropInDiscontinuousConduction    # MotorModelFit.FindsTheL293dsBrakeDeadZone, ...FindsFastDecayOnAHighResistanceMotor...
)
skip=$(IFS='|'; echo "^(${release_only[*]})\$")
ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  BORAM_SANITIZED=1 ctest --test-dir "$root/build-asan" -j2 --output-on-failure -E "$skip"

echo "== fuzzing (libFuzzer, address, undefined)" >&2
"$root/scripts/fuzz.sh"
