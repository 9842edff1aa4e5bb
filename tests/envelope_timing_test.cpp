// Why the compiled firmware's envelope and the section 10 scenario disagree
// (issue 30, item 9): the envelope's centre-of-gravity shift comes 1 s into
// the firmware's control loop, 0.5 s after it arms, the scenario's at 5 s, and
// the firmware holds less in its first seconds of balancing. The same 0.1 rad
// shift, alone, at each time, in simavr.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "cli_runner.hpp"

namespace boram {
namespace envelope_timing_test {

#ifdef BORAM_HAVE_SIMULATED_BOARD

using testing::run_program;
using testing::source_path;
using testing::TempDir;

// The compiled firmware (the build without the reference step, the
// envelope's) standing on the paper's robot with one CG shift of `rad` at
// `at_s`, alone; exit 0 when it stays up.
int shift_alone(const TempDir& dir, double rad, double at_s, double duration_s) {
  const std::string scenario = dir.file(fmt::format("cg-{}.toml", at_s));
  std::ofstream(scenario) << fmt::format(
      "format = \"boram-scenario/1\"\nduration_s = {}\nx_step_m = 0\nimpulse_rad_s = 0\n"
      "theta_step_rad = {}\ntheta_step_time_s = {}\ntheta_step_kind = \"cg\"\n",
      duration_s, rad, at_s);
  return run_program(BORAM_SIMRIG_EXE,
                     {"--firmware", BORAM_FIRMWARE_BALANCE_ELF, "--plant",
                      source_path("datasets/boram-paper/robot.toml"), "--apparatus", "balance",
                      "--scenario", scenario, "--trace", scenario + ".csv"})
      .exit_code;
}

TEST(EnvelopeTiming, TheFirmwareTakesAtFiveSecondsTheShiftItFallsWithAtOne) {
  TempDir dir;
  // The envelope's moment (1 s, an 8 s run) and the scenario's (5 s, 10 s).
  EXPECT_EQ(shift_alone(dir, 0.1, 1, 8), 1);
  EXPECT_EQ(shift_alone(dir, 0.1, 5, 10), 0);
}

// boram-simrig --envelope prints the note: checked in
// SimrigBalance.TheEnvelopeOfTheCompiledFirmwareIsItsOwnScenarioRuns
// (tests/capture_simrig_test.cpp), which runs the search anyway.

#endif

}  // namespace envelope_timing_test
}  // namespace boram
