// Outputs never destroy inputs (src/formats/output_guard.hpp, docs/reliability.md):
// every command refuses, with exit 2 and one error line and before reading
// anything, an output path that is one of its inputs (also through links and
// other spellings), two outputs that are one file, and folders; it refuses to
// replace an existing file that is not its own kind of output unless --force.
// After every refusal the files are byte for byte what they were.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_runner.hpp"

namespace boram {
namespace output_safety_cli_test {

namespace fs = std::filesystem;
using testing::read_text;
using testing::run_boram;
using testing::RunResult;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

// A folder holding copies of the bundled dataset files, run from inside it
// (so that paths can be spelled "imu.csv", "./imu.csv").
class Workspace {
 public:
  Workspace() {
    for (const char* name : {"imu.csv", "robot.toml", "filter.toml", "sim-hardware.toml",
                             "drop-weight.csv", "torque-speed-31370.csv"}) {
      fs::copy_file(source_path(std::string("datasets/boram-paper/") + name), dir_.file(name));
    }
    fs::copy_file(source_path("experiments/imu.toml"), dir_.file("e.toml"));
    fs::copy_file(source_path("datasets/boram-paper/robot.toml"), dir_.file("plant.toml"));
  }
  std::string file(const std::string& name) const { return dir_.file(name); }
  // Runs boram with the working directory in the workspace.
  RunResult run(const std::vector<std::string>& args) const {
    const fs::path before = fs::current_path();
    fs::current_path(dir_.path());
    RunResult r = run_boram(args);
    fs::current_path(before);
    return r;
  }
  // Every regular file's bytes, by name.
  std::map<std::string, std::string> snapshot() const {
    std::map<std::string, std::string> files;
    for (const auto& e : fs::directory_iterator(dir_.path())) {
      if (e.is_regular_file()) files[e.path().filename().string()] = read_text(e.path().string());
    }
    return files;
  }

 private:
  TempDir dir_;
};

// Exit 2, nothing on stdout, exactly one line on stderr: "error: ..."
// containing `part`.
void expect_usage_error(const RunResult& r, const std::string& part) {
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(r.out, "");
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_NE(r.err.find(part), std::string::npos) << r.err;
}

TEST(OutputSafetyCli, AnOutputThatIsAnInputIsRefusedAndTheInputKept) {
  Workspace w;
  fs::create_symlink("imu.csv", w.file("link.csv"));
  fs::create_hard_link(w.file("robot.toml"), w.file("hard.toml"));
  const std::string subdir = w.file("sub");
  fs::create_directory(subdir);
  const std::vector<std::vector<std::string>> cases = {
      {"kalman", "imu.csv", "-o", "imu.csv"},
      {"kalman", "imu.csv", "-o", "./imu.csv"},
      {"kalman", "./imu.csv", "-o", "sub/../imu.csv"},
      {"kalman", "imu.csv", "-o", "link.csv"},  // a symbolic link to the input
      {"kalman", "imu.csv", "-o", w.file("imu.csv")},
      {"gains", "robot.toml", "-o", "robot.toml"},
      {"gains", "robot.toml", "-o", "hard.toml"},  // a hard link to the input
      {"simulate", "robot.toml", "filter.toml", "-o", "filter.toml"},
      {"simulate", "robot.toml", "--plant", "sim-hardware.toml", "-o", "./sim-hardware.toml"},
      {"synth", "e.toml", "--plant", "plant.toml", "-o", "plant.toml"},
      {"synth", "e.toml", "--plant", "plant.toml", "-o", "e.toml"},
      {"fit", "torque-speed", "torque-speed-31370.csv", "--params", "robot.toml", "--write-params",
       "torque-speed-31370.csv"},
      {"validate", "torque-speed-31370.csv", "--params", "robot.toml", "--trace",
       "torque-speed-31370.csv"},
  };
  for (const auto& args : cases) {
    const auto before = w.snapshot();
    expect_usage_error(w.run(args), "refusing to overwrite an input");
    EXPECT_EQ(w.snapshot(), before) << args[1] << " " << args.back();
  }
  // A derived output: synth writes LOG.truth.toml beside LOG.csv.
  fs::copy_file(w.file("robot.toml"), w.file("p.truth.toml"));
  auto before = w.snapshot();
  expect_usage_error(w.run({"synth", "e.toml", "--plant", "p.truth.toml", "-o", "p.csv"}),
                     "--output p.truth.toml is the input p.truth.toml");
  EXPECT_EQ(w.snapshot(), before);
  // The report's page in a folder that holds an input named report.html.
  fs::copy_file(w.file("robot.toml"), w.file("sub/report.html"));
  before = w.snapshot();
  expect_usage_error(w.run({"report", "robot.toml", "sub/report.html", "-o", "sub"}),
                     "is the input sub/report.html");
  EXPECT_EQ(read_text(w.file("sub/report.html")), read_text(w.file("robot.toml")));
  // The message names the flag, the output and the input.
  expect_usage_error(w.run({"kalman", "imu.csv", "-o", "link.csv"}),
                     "--output link.csv is the input imu.csv (the same file): refusing to "
                     "overwrite an input");
}

TEST(OutputSafetyCli, TwoOutputsThatAreOneFileAreRefused) {
  Workspace w;
  const auto before = w.snapshot();
  expect_usage_error(w.run({"gains", "robot.toml", "-o", "g.svg", "--plot", "./g.svg"}),
                     "--output g.svg and --plot ./g.svg are the same file");
  EXPECT_EQ(w.snapshot(), before);
  EXPECT_FALSE(fs::exists(w.file("g.svg")));
}

TEST(OutputSafetyCli, FoldersAreNamedAsFolders) {
  Workspace w;
  expect_usage_error(w.run({"gains", "robot.toml", "-o", "."}),
                     "--output .: is a folder; name the file to write");
  expect_usage_error(w.run({"kalman", "imu.csv", "--params", "."}),
                     ".: is a folder, not a file (--params)");
  expect_usage_error(w.run({"gains", "."}), ".: is a folder, not a file (params)");
}

TEST(OutputSafetyCli, AForeignFileIsReplacedOnlyWithForce) {
  Workspace w;
  const std::string notes = "my notes, not a trace\n";
  write_text(w.file("notes.csv"), notes);
  write_text(w.file("notes.h"), notes);
  write_text(w.file("notes.svg"), notes);
  fs::copy_file(w.file("robot.toml"), w.file("robot-copy.toml"));
  struct Case {
    std::vector<std::string> args;
    std::string target, kind;
  };
  const std::vector<Case> cases = {
      {{"kalman", "imu.csv", "-o", "notes.csv"},
       "notes.csv",
       "a trace CSV written by boram kalman"},
      {{"kalman", "imu.csv", "-o", "drop-weight.csv", "--params", "robot.toml"},
       "drop-weight.csv",
       "a trace CSV written by boram kalman"},
      {{"gains", "robot.toml", "-o", "notes.h"},
       "notes.h",
       "a gains header written by boram gains"},
      {{"gains", "robot.toml", "-o", "robot-copy.toml"},
       "robot-copy.toml",
       "a gains header written by boram gains"},
      {{"gains", "robot.toml", "--plot", "notes.svg"}, "notes.svg", "a figure of the same format"},
      {{"simulate", "robot.toml", "filter.toml", "-o", "notes.csv"},
       "notes.csv",
       "a trace CSV written by boram simulate"},
  };
  for (const Case& c : cases) {
    const auto before = w.snapshot();
    expect_usage_error(w.run(c.args), "exists and is not " + c.kind +
                                          "; not overwriting it (give --force to replace it)");
    EXPECT_EQ(w.snapshot(), before) << c.target;
  }
  // With --force, the file is replaced by the command's output.
  RunResult r = w.run({"gains", "robot.toml", "-o", "notes.h", "--force"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_text(w.file("notes.h")).rfind("// Generated by `boram gains`", 0), 0u);
  // Its own earlier output is replaced without --force.
  r = w.run({"gains", "robot.toml", "filter.toml", "-o", "notes.h"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = w.run({"kalman", "imu.csv", "-o", "t.csv"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = w.run({"kalman", "imu.csv", "-o", "t.csv", "--zero-counts", "512"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // An empty file (mktemp's, or touched beforehand) holds nothing to lose: it
  // is written without --force, whatever the output's kind.
  for (const char* name : {"empty.h", "empty.csv", "empty.svg"}) write_text(w.file(name), "");
  r = w.run({"gains", "robot.toml", "-o", "empty.h", "--plot", "empty.svg"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_text(w.file("empty.h")).rfind("// Generated by `boram gains`", 0), 0u);
  EXPECT_NE(read_text(w.file("empty.svg")).find("<svg"), std::string::npos);
  r = w.run({"kalman", "imu.csv", "-o", "empty.csv"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // --force never lets an output overwrite an input.
  const auto before = w.snapshot();
  expect_usage_error(w.run({"kalman", "imu.csv", "-o", "imu.csv", "--force"}),
                     "refusing to overwrite an input");
  EXPECT_EQ(w.snapshot(), before);
}

// A captured log is the one thing a user cannot make again at a keyboard:
// `capture -o` refuses any existing log (issue 30, item 1), not only a
// foreign file, before the port is opened; with --force the old log is kept
// as LOG.~N~, and only once the firmware has answered (capture_simrig_test).
TEST(OutputSafetyCli, CaptureRefusesAnExistingLogUnlessForced) {
  Workspace w;
  const auto before = w.snapshot();
  for (const char* log : {"drop-weight.csv", "torque-speed-31370.csv"}) {
    expect_usage_error(
        w.run({"capture", "--port", "no-such-port", "--experiment", "e.toml", "-o", log,
               "--supply-v", "9", "--encoder-cpr", "128"}),
        std::string("--output ") + log +
            ": exists and is a boram log; not replacing it (choose another file, or give "
            "--force to replace it; the old one is then kept beside it as " +
            log + ".~N~)");
    EXPECT_EQ(w.snapshot(), before) << log;
  }
  // With --force, a port that does not answer leaves the old log where it was.
  RunResult r = w.run({"capture", "--port", "no-such-port", "--experiment", "e.toml", "-o",
                       "drop-weight.csv", "--supply-v", "9", "--encoder-cpr", "128", "--force"});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(w.snapshot(), before);
}

// synth replaces its own earlier logs only (`# source = boram synth`): a
// captured log, or any other, is refused without --force, so that a
// synthetic run never overwrites a real one.
TEST(OutputSafetyCli, SynthReplacesOnlyItsOwnLogs) {
  Workspace w;
  std::string text = read_text(w.file("imu.csv"));
  const std::size_t at = text.find("# source = boram synth (simulated robot)\n");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 41, "# firmware = boram-logger 1.0\n# port = /dev/ttyUSB0\n");
  write_text(w.file("captured.csv"), text);
  const auto before = w.snapshot();
  expect_usage_error(w.run({"synth", "e.toml", "--plant", "plant.toml", "-o", "captured.csv"}),
                     "--output captured.csv: exists and is not a log written by boram synth; not "
                     "overwriting it (give --force to replace it)");
  EXPECT_EQ(w.snapshot(), before);
  // Its own earlier log is replaced as before.
  const RunResult r = w.run({"synth", "e.toml", "--plant", "plant.toml", "-o", "imu.csv"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(OutputSafetyCli, WriteParamsUpdatesItsOwnFileEvenWhenItIsAnInput) {
  Workspace w;
  // The README's workflow: the file of identified values is read and updated.
  RunResult r = w.run({"fit", "drop-weight", "drop-weight.csv", "--write-params", "id.toml"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = w.run({"fit", "torque-speed", "torque-speed-31370.csv", "--params", "robot.toml", "id.toml",
             "--write-params", "./id.toml"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string id = read_text(w.file("id.toml"));
  EXPECT_NE(id.find("[provenance.drop_weight]"), std::string::npos) << id;
  EXPECT_NE(id.find("[provenance.torque_speed]"), std::string::npos) << id;
  // A hand-written parameter file is never its target, --force or not, and
  // the refusal comes before the fit runs.
  for (bool force : {false, true}) {
    const auto before = w.snapshot();
    std::vector<std::string> args = {"fit", "drop-weight", "drop-weight.csv", "--write-params",
                                     "robot.toml"};
    if (force) args.push_back("--force");
    expect_usage_error(w.run(args), "robot.toml: has no [provenance] table");
    EXPECT_EQ(w.snapshot(), before);
  }
}

// Every file a command writes is announced on stderr as "wrote PATH", with
// --json as without, and stdout holds only the result: one JSON object.
TEST(OutputSafetyCli, EveryWrittenFileIsAnnouncedOnStderrAndStdoutHoldsOnlyTheResult) {
  TempDir dir;
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  struct Case {
    std::vector<std::string> args;
    std::vector<std::string> written;
  };
  const std::vector<Case> cases = {
      {{"gains", robot, "-o", dir.file("g.h"), "--plot", dir.file("g.svg")},
       {dir.file("g.h"), dir.file("g.svg")}},
      {{"simulate", robot, "-o", dir.file("s.csv"), "--plot", dir.file("s.svg")},
       {dir.file("s.csv"), dir.file("s.svg")}},
      {{"fit", "drop-weight", source_path("datasets/boram-paper/drop-weight.csv"), "--write-params",
        dir.file("dw.toml")},
       {dir.file("dw.toml")}}};
  for (const Case& c : cases) {
    for (const bool json : {false, true}) {
      std::vector<std::string> args = c.args;
      if (json) args.push_back("--json");
      const RunResult r = run_boram(args);
      ASSERT_EQ(r.exit_code, 0) << args[0] << ": " << r.err;
      for (const std::string& path : c.written) {
        EXPECT_NE(r.err.find("wrote " + path), std::string::npos) << args[0] << ": " << r.err;
        EXPECT_EQ(r.out.find("wrote "), std::string::npos) << args[0] << ": " << r.out;
      }
      if (json) {
        EXPECT_TRUE(nlohmann::json::accept(r.out)) << args[0] << ": " << r.out.substr(0, 200);
      }
    }
  }
}

}  // namespace output_safety_cli_test
}  // namespace boram
