// What the fuzz targets (fuzz/, docs/reliability.md "Fuzzing") found, each
// input inlined as the fuzzer reduced it, and the fix it checks.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <deque>
#include <string>
#include <vector>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "formats/experiment.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "link/capture.hpp"
#include "onboard/boram_protocol.h"

namespace boram {
namespace fuzz_findings_test {

template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

const std::string kHead =
    "# format = boram-log/1\n# experiment = free\n# encoder_cpr = 128\nt_s,enc_left\n";

// log_reader: a number below the smallest double is not "not finite": it is
// the nearest double, a signed zero (from_chars calls both ends out of range).
TEST(FuzzFindings, LogNumbersThatUnderflowReadAsZero) {
  Log log = parse_log(kHead + "1e-400,0\n1e-3,1\n", "run.csv");
  ASSERT_EQ(log.rows(), 2u);
  EXPECT_EQ(log.t_s[0], 0.0);
  EXPECT_FALSE(std::signbit(log.t_s[0]));
  EXPECT_TRUE(std::signbit(parse_log(kHead + "-1e-999999,0\n", "run.csv").t_s[0]));
  // The second row's t_s is -0: not after the first.
  EXPECT_EQ(error_of([] { parse_log(kHead + "1e-400,0\n-1e-400,1\n", "run.csv"); }),
            "run.csv:6: t_s = -1e-400 does not increase (previous row: 0)");
  // Subnormals keep their value; too large is still refused.
  Log tiny = parse_log(kHead + "4.9e-324,0\n", "run.csv");
  EXPECT_EQ(tiny.t_s[0], 4.9e-324);
  EXPECT_EQ(error_of([] { parse_log(kHead + "1e999,0\n", "run.csv"); }),
            "run.csv:5: column 't_s': '1e999' is not finite");
}

// log_reader: a `# experiment = ...` after the rows changed the metadata but
// not the log's experiment (and so for format and encoder_cpr).
TEST(FuzzFindings, LogFixedKeysAfterTheHeaderAreRefused) {
  for (const char* key : {"format", "experiment", "encoder_cpr"}) {
    const std::string text = kHead + "0,0\n# " + key + " = imu\n";
    EXPECT_EQ(error_of([&] { parse_log(text, "run.csv"); }),
              std::string("run.csv:6: '") + key +
                  "' after the column header (line 4): format, experiment and encoder_cpr "
                  "belong before it");
  }
  // Other keys after the rows are still welcome (a capture's closing counters).
  EXPECT_EQ(parse_log(kHead + "0,0\n# frames_lost = 0\n", "run.csv").meta("frames_lost"), "0");
}

// experiment_reader: a drop-weight run shorter than the default release time
// was refused naming release_s, a key the file does not hold, and no line.
TEST(FuzzFindings, ExperimentTooShortForTheDefaultReleaseNamesDuration) {
  const std::string text =
      "format = \"boram-experiment/1\"\nexperiment = \"drop-weight\"\nsample_rate_hz = 500\n"
      "duration_s = 1\nload_mass_kg = 0.059\npulley_radius_m = 0.0293\n";
  EXPECT_EQ(error_of([&] { parse_experiment(text, "x.toml"); }),
            "x.toml:4: key 'duration_s' = 1: must be longer than the release time (release_s, "
            "default 1 s)");
  EXPECT_EQ(error_of([&] { parse_experiment(text + "release_s = 2\n", "x.toml"); }),
            "x.toml:7: key 'release_s' = 2: must come before the end (duration_s)");
}

// params_reader, experiment_reader: inputs on which toml++ 3.3.0 itself
// misbehaves when compiled with its assertions or with UBSan (upstream
// marzer/tomlplusplus #190, #295, PR #301). Debian's library, which boram
// links, reports them as parse errors; these pin that down.
TEST(FuzzFindings, TomlInputsThatUpsetTomlPlusPlusAreCleanErrors) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[%", "x.toml:1: not a valid TOML file: "},
      {"[[[1]]]", "x.toml:1: not a valid TOML file: "},
      {std::string("\n\xcd\x8b\n"), "x.toml:2: not a valid TOML file: "},
      {std::string("format = \"boram-params/1\"\nx\xcc\xaa = 1\n"),
       "x.toml:2: not a valid TOML file: "},
  };
  for (const auto& [text, want] : cases) {
    const std::string params = error_of([&] { ParamSet::parse(text, "x.toml"); });
    EXPECT_EQ(params.rfind(want, 0), 0u) << params;
    const std::string experiment = error_of([&] { parse_experiment(text, "x.toml"); });
    EXPECT_EQ(experiment.rfind(want, 0), 0u) << experiment;
  }
}

// capture_stream: a sample frame that arrives twice (same tick) became a
// second row with the same t_s, and the log no longer read.
class ScriptedLink : public ByteLink {
 public:
  std::deque<std::vector<std::uint8_t>> reads;
  bool write(const std::uint8_t*, std::size_t) override { return true; }
  long read(std::uint8_t* buf, std::size_t cap, unsigned) override {
    if (reads.empty()) return -1;  // then the port is gone
    std::vector<std::uint8_t> r = reads.front();
    reads.pop_front();
    EXPECT_LE(r.size(), cap);
    std::memcpy(buf, r.data(), r.size());
    return static_cast<long>(r.size());
  }
  std::string name() const override { return "scripted"; }

  void frame(const bp_message& m) {
    std::uint8_t wire[BP_MAX_WIRE];
    const std::size_t n = bp_encode(&m, wire);
    reads.emplace_back(wire, wire + n);
  }
};

TEST(FuzzFindings, CaptureDropsARepeatedSampleFrame) {
  ScriptedLink link;
  bp_message m{};
  m.type = BP_HELLO;
  m.u.hello.protocol_version = BP_PROTOCOL_VERSION;
  m.u.hello.f_cpu_hz = 16000000;
  std::strcpy(m.u.hello.name, "boram-logger 1.0");
  std::strcpy(m.u.hello.mcu, "atmega168");
  link.frame(m);
  m = bp_message{};
  m.type = BP_CONFIGURED;
  m.u.configured.period_cycles = 32000;
  link.frame(m);
  for (int tick : {0, 1, 1, 2}) {
    m = bp_message{};
    m.type = BP_SAMPLE;
    m.u.sample.tick = static_cast<std::uint16_t>(tick);
    m.u.sample.enc_left = static_cast<std::int16_t>(tick * 3);
    link.frame(m);
  }
  testing::TempDir dir;
  CaptureSetup setup;
  setup.experiment = "free";
  setup.encoder_cpr = 128;
  setup.supply_V = 9.0;
  setup.duties = {0.5};
  std::atomic<bool> stop{false};
  const CaptureResult r = run_capture(link, setup, dir.file("run.csv"), stop);
  EXPECT_EQ(r.end, CaptureEnd::kPortLost);
  EXPECT_EQ(r.progress.samples, 3u);
  const Log log = read_log(dir.file("run.csv"));
  EXPECT_EQ(log.t_s, (std::vector<double>{0, 0.002, 0.004}));
  EXPECT_EQ(log.enc_left, (std::vector<std::int64_t>{0, 3, 6}));
  EXPECT_EQ(log.meta("frames_lost"), "0");
}

}  // namespace fuzz_findings_test
}  // namespace boram
