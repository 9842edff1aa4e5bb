// src/present/subprocess.hpp: the one way boram and its tests run another
// program. Checked on /bin/sh, whose behaviour is known.
#include "present/subprocess.hpp"

#include <gtest/gtest.h>
#include <signal.h>

#include "cli_runner.hpp"
#include "core/error.hpp"

namespace boram {
namespace subprocess_test {

const std::string kSh = "/bin/sh";

TEST(Subprocess, CapturesBothStreamsAndTheExitCode) {
  const Child::Output r = run_captured(kSh, {"-c", "echo out; echo err >&2; exit 3"});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.out, "out\n");
  EXPECT_EQ(r.err, "err\n");
}

// Both pipes are drained together: a child that fills one while this side
// would be waiting on the other does not hang.
TEST(Subprocess, LargeOutputOnBothStreamsDoesNotBlock) {
  const Child::Output r = run_captured(
      kSh,
      {"-c", "head -c 300000 /dev/zero | tr '\\0' a >&2; head -c 200000 /dev/zero | tr '\\0' b"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out, std::string(200000, 'b'));
  EXPECT_EQ(r.err, std::string(300000, 'a'));
}

TEST(Subprocess, AKilledProgramIs128PlusTheSignalAndWaitForTimesOut) {
  SpawnOptions o;
  o.out = ChildStream::kNull;
  Child c = Child::spawn(kSh, {"-c", "sleep 10"}, o);
  EXPECT_FALSE(c.wait_for(0.05).has_value());
  EXPECT_EQ(c.stop(SIGTERM), 128 + SIGTERM);
  EXPECT_EQ(c.wait(), 128 + SIGTERM);  // the same again
  Child done = Child::spawn(kSh, {"-c", "exit 0"});
  EXPECT_EQ(done.wait_for(5.0).value_or(-1), 0);
}

TEST(Subprocess, StdinFromDevNullAndStderrToAFile) {
  testing::TempDir dir;
  SpawnOptions o;
  o.in = ChildStream::kNull;
  o.out = ChildStream::kPipe;
  o.err = ChildStream::kFile;
  o.err_file = dir.file("err.txt");
  Child::Output r = Child::spawn(kSh, {"-c", "cat; echo to-file >&2; echo done"}, o).communicate();
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out, "done\n");  // cat read an empty stdin
  EXPECT_EQ(testing::read_text(dir.file("err.txt")), "to-file\n");
}

TEST(Subprocess, AProgramThatCannotRunIsAnErrorNamingIt) {
  try {
    Child::spawn("/nonexistent/program", {});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot run /nonexistent/program"), std::string::npos)
        << e.what();
  }
  // The tests' runner says it as a shell does.
  const testing::RunResult r = testing::run_program("/nonexistent/program", {});
  EXPECT_EQ(r.exit_code, 127);
  EXPECT_NE(r.err.find("/nonexistent/program"), std::string::npos);
}

}  // namespace subprocess_test
}  // namespace boram
