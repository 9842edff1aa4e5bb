// Physical plausibility (src/core/plausible.hpp): one table of ranges, used
// by the parameter-file reader, the experiment reader, the log metadata and
// the flags. The paper's robot and a robot far bigger than it pass; typos
// and nonsense are refused with the range and its unit, flags as usage
// errors (exit 2) before any file is read or port opened.
#include <gtest/gtest.h>

#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "core/plausible.hpp"
#include "formats/experiment.hpp"
#include "formats/params.hpp"

namespace boram {
namespace plausible_ranges_test {

using testing::read_text;
using testing::run_boram;
using testing::RunResult;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

std::string with(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::string paper_robot() { return read_text(source_path("datasets/boram-paper/robot.toml")); }

// A person-carrying two-wheeler: two orders of magnitude above the paper's
// robot in mass, six times its wheel, a 48 V hub-motor drive.
constexpr const char* kBigRobot = R"(format = "boram-params/1"
[body]
mass_kg = 90.0
inertia_kgm2 = 12.0
cg_distance_m = 0.9
[wheel]
mass_kg = 6.0
radius_m = 0.25
[motor]
torque_constant_Nm_per_A = 1.6
resistance_ohm = 0.25
inertia_kgm2 = 0.4
friction_torque_Nm = 0.8
[drive]
supply_V = 48.0
pwm_hz = 20000
[sensors]
encoder_cpr = 4096
)";

TEST(ParamsPlausible, ThePaperRobotAndABigRobotPass) {
  EXPECT_NO_THROW(robot_params(ParamSet::parse(paper_robot(), "robot.toml")));
  const RobotParams big = robot_params(ParamSet::parse(kBigRobot, "big.toml"));
  EXPECT_EQ(big.body_mass_kg, 90.0);
  // And the big robot goes all the way through the design.
  TempDir dir;
  write_text(dir.file("big.toml"), kBigRobot);
  RunResult r = run_boram({"gains", dir.file("big.toml"), "-o", dir.file("big.h")});
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(ParamsPlausible, TyposAndNonsenseAreRefusedWithTheRangeAndUnit) {
  struct Case {
    std::string from, to, message;
  };
  const std::vector<Case> cases = {
      {"radius_m = 0.041", "radius_m = 41",
       "robot.toml:13: key 'wheel.radius_m' = 41: must be above 0 and at most 1 m (a wheel "
       "radius)"},
      {"mass_kg = 0.462", "mass_kg = 462",
       "robot.toml:7: key 'body.mass_kg' = 462: must be above 0 and at most 200 kg (a body "
       "mass)"},
      {"pwm_hz = 31370", "pwm_hz = 31370.5",
       "robot.toml:23: key 'drive.pwm_hz' = 31370.5: must be a whole number (a PWM frequency, in "
       "Hz)"},
      {"encoder_cpr = 128", "encoder_cpr = 128.5",
       "robot.toml:26: key 'sensors.encoder_cpr' = 128.5: must be a whole number (an encoder "
       "resolution, in counts/rev)"},
      {"inertia_kgm2 = 0.00053", "inertia_kgm2 = 1e300",
       "robot.toml:18: key 'motor.inertia_kgm2' = 1e+300: must be above 0 and at most 10 kg m^2 "
       "(an actuator inertia)"},
      {"friction_torque_Nm = 0.0019", "friction_torque_Nm = 10",
       "robot.toml:19: key 'motor.friction_torque_Nm' = 10: must be between 0 N m and 5 N m (a "
       "friction torque)"},
      {"supply_V = 9.0", "supply_V = 9000.0",
       "robot.toml:22: key 'drive.supply_V' = 9000: must be above 0 and at most 100 V (a supply "
       "voltage)"},
  };
  for (const Case& c : cases) {
    try {
      ParamSet::parse(with(paper_robot(), c.from, c.to), "robot.toml");
      ADD_FAILURE() << "accepted " << c.to;
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()), c.message);
    }
  }
  // The sign rules keep their own words.
  EXPECT_THROW(ParamSet::parse(with(paper_robot(), "radius_m = 0.041", "radius_m = -1"), "r"),
               Error);
}

TEST(ParamsPlausible, RangesPrintShortBoundsAndRejectNonFinite) {
  const PlausibleRange* baud = plausible_range("capture.baud");
  ASSERT_NE(baud, nullptr);
  EXPECT_EQ(implausible(*baud, 0), "must be between 300 baud and 4000000 baud (a baud rate)");
  EXPECT_EQ(implausible(*baud, 250000), std::nullopt);
  EXPECT_EQ(implausible(*baud, 250000.5), "must be a whole number (a baud rate, in baud)");
  EXPECT_EQ(implausible("lqr.q", 1e13), "must be between 0 and 1e+12 (a state weight)");
  EXPECT_TRUE(implausible("load.mass_kg", std::numeric_limits<double>::quiet_NaN()));
  EXPECT_TRUE(implausible("load.mass_kg", std::numeric_limits<double>::infinity()));
  EXPECT_EQ(implausible("no.such.quantity", 1e300), std::nullopt);
  EXPECT_EQ(plausible_range("no.such.quantity"), nullptr);
}

TEST(ParamsPlausible, ExperimentDurationIsCappedAt3600s) {
  const std::string text = read_text(source_path("experiments/imu.toml"));
  const std::size_t at = text.find("\nduration_s");
  ASSERT_NE(at, std::string::npos);
  const std::string line = text.substr(at + 1, text.find('\n', at + 1) - at - 1);
  try {
    parse_experiment(with(text, line, "duration_s = 1e7"), "e.toml");
    ADD_FAILURE() << "accepted duration_s = 1e7";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("key 'duration_s' = 10000000: must be above 0 and at most "
                                         "3600 s (an experiment duration)"),
              std::string::npos)
        << e.what();
  }
  // synth refuses it at once (it used to run without end).
  TempDir dir;
  write_text(dir.file("e.toml"), with(text, line, "duration_s = 1e7"));
  RunResult r =
      run_boram({"synth", dir.file("e.toml"), "--plant",
                 source_path("datasets/boram-paper/robot.toml"), "-o", dir.file("out.csv")});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("at most 3600 s"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("out.csv")));
}

// Exit 2 and one error line naming the flag and the range.
void expect_flag_refused(const std::vector<std::string>& args, const std::string& part) {
  RunResult r = run_boram(args);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_NE(r.err.find(part), std::string::npos) << r.err;
}

TEST(PlausibleFlagsCli, NonsenseFlagsAreUsageErrors) {
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  const std::string ts = source_path("datasets/boram-paper/torque-speed-31370.csv");
  const std::string dw = source_path("datasets/boram-paper/drop-weight.csv");
  const std::string imu = source_path("datasets/boram-paper/imu.csv");
  expect_flag_refused({"fit", "drop-weight", dw, "--mass-kg", "1e300"},
                      "--mass-kg: 1e300 is out of range: must be above 0 and at most 50 kg");
  expect_flag_refused({"fit", "drop-weight", dw, "--pulley-radius-m", "29.3"},
                      "--pulley-radius-m: 29.3 is out of range");
  expect_flag_refused({"fit", "torque-speed", ts, "--params", robot, "--friction-Nm", "10"},
                      "--friction-Nm: 10 is out of range: must be between 0 N m and 5 N m");
  expect_flag_refused({"fit", "torque-speed", ts, "--params", robot, "--inertia-kgm2", "1e300"},
                      "--inertia-kgm2: 1e300 is out of range");
  expect_flag_refused({"kalman", imu, "--zero-counts", "5000"},
                      "--zero-counts: 5000 is out of range: must be between 0 counts and 1023 "
                      "counts (an ADC zero)");
  expect_flag_refused({"kalman", imu, "--q-angle", "-1"}, "--q-angle: -1 is out of range");
  expect_flag_refused({"simulate", robot, "--gain-scale", "1e300"},
                      "--gain-scale: 1e300 is out of range: must be between 0 and 100");
  expect_flag_refused({"gains", robot, "--ts", "0"},
                      "--ts: 0 is out of range: must be between 0.0001 s and 1 s (a controller "
                      "sample period)");
  expect_flag_refused({"gains", robot, "--r", "0"}, "--r: 0 is out of range");
  expect_flag_refused({"gains", robot, "--q", "100,nan,1,1"}, "--q: nan is out of range");
  expect_flag_refused({"gains", robot, "--ts", "abc"}, "--ts");
}

// A mistyped command is named with the nearest known one (exit 2); a word
// near none is named with the known ones only; `boram help` is --help.
TEST(PlausibleFlagsCli, AnUnknownCommandIsNamedWithTheNearestKnownOne) {
  expect_flag_refused({"fitt", "drop-weight"},
                      "'boram fitt' is not a command (did you mean 'boram fit'?); the commands "
                      "of 'boram' are: ");
  expect_flag_refused({"fit", "motr", "x.csv"},
                      "'boram fit motr' is not a command (did you mean 'boram fit motor'?)");
  expect_flag_refused({"fit", "drop-weigth"}, "(did you mean 'boram fit drop-weight'?)");
  RunResult far = run_boram({"balance"});
  EXPECT_EQ(far.exit_code, 2);
  EXPECT_EQ(far.err.find("did you mean"), std::string::npos) << far.err;
  EXPECT_NE(far.err.find("'boram balance' is not a command; the commands of 'boram' are: "),
            std::string::npos)
      << far.err;
  EXPECT_NE(far.err.find("gains"), std::string::npos) << far.err;
  RunResult help = run_boram({"help"});
  EXPECT_EQ(help.exit_code, 0) << help.err;
  EXPECT_NE(help.out.find("Subcommands:"), std::string::npos) << help.out;
  EXPECT_EQ(help.err, "");
}

TEST(PlausibleFlagsCli, CaptureChecksEveryFlagBeforeOpeningThePort) {
  // The port and the experiment file do not exist: a flag checked after
  // opening or reading them would fail with another message, exit 1.
  const std::vector<std::string> base = {"capture",
                                         "--port",
                                         "/nonexistent/tty",
                                         "--experiment",
                                         "/nonexistent/e.toml",
                                         "-o",
                                         "/nonexistent/out.csv"};
  struct Case {
    std::string flag, value, message;
  };
  const std::vector<Case> cases = {
      {"--baud", "0", "--baud: 0 is out of range: must be between 300 baud and 4000000 baud"},
      {"--handshake-timeout", "-1", "--handshake-timeout: -1 is out of range"},
      {"--duration", "0", "--duration: 0 is out of range: must be above 0 and at most 3600 s"},
      {"--duration", "-1", "--duration: -1 is out of range"},
      {"--duration", "1e7", "--duration: 1e7 is out of range"},
      {"--supply-v", "-9", "--supply-v: -9 is out of range: must be above 0 and at most 100 V"},
      {"--encoder-cpr", "-5", "--encoder-cpr: -5 is out of range"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> args = base;
    args.push_back(c.flag);
    args.push_back(c.value);
    expect_flag_refused(args, c.message);
  }
  // With good flags, the same command gets as far as the experiment file.
  RunResult r = run_boram(base);
  EXPECT_EQ(r.exit_code, 1) << r.err;
}

}  // namespace plausible_ranges_test
}  // namespace boram
