// The small ones of issue 30 (item 14): conventions the commands keep
// (docs/usage.md, "Common rules") and messages that say what they mean.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cctype>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cli_runner.hpp"

namespace boram {
namespace cli_conventions_test {

using testing::read_text;
using testing::run_boram;
using testing::run_program;
using testing::RunResult;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const std::string kRobot = source_path("datasets/boram-paper/robot.toml");

// The subcommands' lines of a --help text ("  name   Description...").
std::vector<std::pair<std::string, std::string>> subcommand_lines(const std::string& help) {
  std::vector<std::pair<std::string, std::string>> out;
  const std::size_t at = help.find("Subcommands:\n");
  if (at == std::string::npos) return out;
  std::istringstream lines(help.substr(at + 13));
  const std::regex line("^  ([a-z-]+) +(.+)$");
  for (std::string l; std::getline(lines, l) && !l.empty();) {
    std::smatch m;
    if (std::regex_match(l, m, line)) out.emplace_back(m[1], m[2]);
  }
  return out;
}

// Every command's one-line description, at each level, starts with a
// capital letter (`capture`'s did not).
TEST(CliConventions, EveryCommandsHelpLineStartsWithACapital) {
  std::vector<std::vector<std::string>> todo = {{}};
  std::size_t seen = 0;
  while (!todo.empty()) {
    std::vector<std::string> path = todo.back();
    todo.pop_back();
    std::vector<std::string> args = path;
    args.push_back("--help");
    const RunResult r = run_boram(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    for (const auto& [name, description] : subcommand_lines(r.out)) {
      ++seen;
      EXPECT_TRUE(std::isupper(static_cast<unsigned char>(description[0])))
          << "boram " << fmt::format("{}", fmt::join(path, " ")) << " " << name << ": "
          << description;
      std::vector<std::string> sub = path;
      sub.push_back(name);
      todo.push_back(sub);
    }
  }
  EXPECT_GT(seen, 15u);
}

#if defined(BORAM_HAVE_SIMULATED_BOARD)
TEST(CliConventions, SimrigSaysItsVersion) {
  const RunResult r = run_program(BORAM_SIMRIG_EXE, {"--version"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const RunResult boram = run_boram({"--version"});
  ASSERT_EQ(boram.exit_code, 0);
  // The same version as boram's ("boram 0.x.y").
  EXPECT_EQ(r.out, "boram-simrig" + boram.out.substr(boram.out.find(' '))) << r.out;
}
#endif

// `report -o` names a folder: an existing file there is a usage error (exit
// 2, before anything is read or written), as every output path's is.
TEST(CliConventions, ReportToAFileIsAUsageError) {
  TempDir dir;
  const std::string file = dir.file("page.html");
  write_text(file, "mine\n");
  const RunResult r = run_boram({"report", kRobot, "-o", file});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_NE(r.err.find(file + ": is a file; -o names the folder to write report.html into"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(read_text(file), "mine\n");
}

// A log given as the experiment is named as a log, with the experiment file
// it was run from, not reported as a TOML syntax error.
TEST(CliConventions, CaptureTakesALogForItsExperimentAsALog) {
  const std::string log = source_path("datasets/boram-paper/drop-weight.csv");
  const RunResult r =
      run_boram({"capture", "--port", "/dev/null", "--experiment", log, "-o",
                 "/nonexistent/out.csv", "--supply-v", "9", "--encoder-cpr", "128"});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(r.err,
            "error: " + log +
                ":1: is a boram log (experiment = drop-weight), not an experiment file: give "
                "--experiment the TOML file a run is made from (this log's was "
                "../../experiments/drop-weight.toml)\n");
}

// Two wheels' own drives: the line says how much the wheels' gains differ
// (right R 1.1248 R, left 1.1245 R, the same drops: 0.027 %) and what each
// scale is, not "gain x 1.1245" as if the left wheel were 12 % stronger.
TEST(CliConventions, GainsSaysHowMuchTheWheelsDriveLawsDiffer) {
  TempDir dir;
  const double K = 0.4199, R = 119.1;
  const std::string id = dir.file("id.toml");
  write_text(id, fmt::format("format = \"boram-params/1\"\n[drive_model]\nstructure = "
                             "\"h-bridge-slow-decay\"\ndriver_drop_V = 1.0\ndiode_drop_V = 0.7\n"
                             "inductance_H = 0.5\n[drive_model.left]\ntorque_constant_Nm_per_A = "
                             "{}\nresistance_ohm = {}\n[drive_model.right]\n"
                             "torque_constant_Nm_per_A = {}\nresistance_ohm = {}\n",
                             K, 1.1245 * R, K, 1.1248 * R));
  const RunResult r = run_boram({"gains", kRobot, id});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const double differ = 100 * (1.1248 / 1.1245 - 1);
  EXPECT_NE(r.out.find(fmt::format("the wheels' forward gains differ by {:.2g} % (right against "
                                   "left)",
                                   differ)),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("left x 1.1245, right x 1.1248"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("gain x"), std::string::npos) << r.out;
}

}  // namespace cli_conventions_test
}  // namespace boram
