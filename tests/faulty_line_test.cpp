// A faulty serial line between boram-simrig and boram capture
// (tests/faulty_line.hpp, docs/reliability.md "A faulty serial line"). Each
// case runs the built logging firmware in simavr, puts the relay with one
// scripted, seeded set of faults between its pty and capture's port, and
// holds the log to what the relay knows it did:
//   - every row equals the sample the firmware sent with that tick,
//   - the rows are exactly the samples that reached capture intact and in
//     order, up to the end of the run or the fault that ended it,
//   - frames_lost, frames_corrupt and frames_out_of_order are exactly the
//     counts worked out from the relay's two streams (line_truth below),
//   - the log is read by boram's log reader and fitted by `boram fit`,
//   - one clear warning or error line on stderr, and the right exit code.
#if defined(BORAM_HAVE_SIMULATED_BOARD)

#include "faulty_line.hpp"

#include <gtest/gtest.h>
#include <signal.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "background_program.hpp"
#include "cli_runner.hpp"
#include "formats/log.hpp"

namespace boram::testing {
namespace faulty_line_test {

// One sample as the firmware sent it; tick and encoder counts unwrapped over
// every sample the firmware sent.
struct SentSample {
  std::int64_t tick = 0;
  std::int64_t enc_left = 0, enc_right = 0;
  bp_sample sample{};
};

// What capture must have made of the bytes the relay wrote to it. A piece
// of the host's stream between two 0x00 is intact if it is byte for byte a
// frame the firmware sent whole and valid, and damaged otherwise. From
// capture's CONFIGURED on (capture counts from there) to the first intact
// FINISHED:
//   - each damaged piece is one corrupt frame (an empty piece is nothing),
//   - an intact sample becomes a row if its tick is after the last row's,
//     else it is out of order,
//   - the run's samples are FINISHED's count, or the last row's tick + 1
//     when no FINISHED came (a run cut short); lost = samples - rows -
//     skipped (a FINISHED counting fewer samples than the rows is a
//     firmware that restarted).
struct LineTruth {
  std::vector<SentSample> sent;
  std::vector<std::int64_t> rows;
  std::uint64_t lost = 0, corrupt = 0, out_of_order = 0, skipped = 0;
  std::uint64_t damaged = 0;           // samples of the run that reached capture in no intact copy
  std::uint64_t forged = 0;            // damaged pieces that pass the check anyway (must be 0)
  std::uint64_t firmware_corrupt = 0;  // frames that left the firmware broken (a reset cuts one)
  bool finished = false, restarted = false;
  double period_s = 0;
};

std::vector<std::string> pieces(const std::vector<std::uint8_t>& stream) {
  std::vector<std::string> out;
  std::string cur;
  for (std::uint8_t b : stream) {
    if (b == 0) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(static_cast<char>(b));
    }
  }
  return out;  // a last piece without its 0x00 never reached capture's reader
}

bool decode(const std::string& piece, bp_message& m) {
  return bp_decode(reinterpret_cast<const std::uint8_t*>(piece.data()), piece.size(), &m) == 1;
}

LineTruth line_truth(const std::vector<std::uint8_t>& from_firmware,
                     const std::vector<std::uint8_t>& to_host) {
  LineTruth t;
  std::map<std::string, bp_message> sent_whole;
  std::map<std::string, std::size_t> sample_index;
  std::uint32_t f_cpu = 0, period = 0;
  for (const std::string& p : pieces(from_firmware)) {
    if (p.empty()) continue;
    bp_message m;
    if (!decode(p, m)) {
      ++t.firmware_corrupt;
      continue;
    }
    sent_whole[p] = m;
    if (m.type == BP_HELLO) f_cpu = m.u.hello.f_cpu_hz;
    if (m.type == BP_CONFIGURED) period = m.u.configured.period_cycles;
    if (m.type != BP_SAMPLE) continue;
    SentSample s;
    s.sample = m.u.sample;
    if (t.sent.empty()) {
      s.tick = m.u.sample.tick;
      s.enc_left = m.u.sample.enc_left;
      s.enc_right = m.u.sample.enc_right;
    } else {
      const SentSample& last = t.sent.back();
      s.tick = last.tick + bp_tick_gap(last.sample.tick, m.u.sample.tick);
      s.enc_left =
          last.enc_left + static_cast<std::int16_t>(m.u.sample.enc_left - last.sample.enc_left);
      s.enc_right =
          last.enc_right + static_cast<std::int16_t>(m.u.sample.enc_right - last.sample.enc_right);
    }
    sample_index[p] = t.sent.size();
    t.sent.push_back(s);
  }
  if (f_cpu > 0) t.period_s = static_cast<double>(period) / f_cpu;

  bool counting = false;
  std::int64_t fw_ticks = 0;
  std::set<std::int64_t> arrived;
  for (const std::string& p : pieces(to_host)) {
    if (p.empty()) continue;
    auto it = sent_whole.find(p);
    if (it == sent_whole.end()) {
      bp_message m;
      if (decode(p, m)) ++t.forged;
      if (counting) ++t.corrupt;
      continue;
    }
    const bp_message& m = it->second;
    if (!counting) {
      counting = m.type == BP_CONFIGURED;
      continue;
    }
    if (m.type == BP_SAMPLE) {
      const std::int64_t tick = t.sent[sample_index.at(p)].tick;
      arrived.insert(tick);
      if (t.rows.empty() || tick > t.rows.back()) {
        t.rows.push_back(tick);
      } else {
        ++t.out_of_order;
      }
    } else if (m.type == BP_OVERRUN) {
      t.skipped = m.u.overrun.total_skipped;
    } else if (m.type == BP_FINISHED) {
      if (!t.rows.empty() && m.u.finished.ticks < static_cast<std::uint64_t>(t.rows.back() + 1)) {
        t.restarted = true;
      } else {
        t.finished = true;
        fw_ticks = m.u.finished.ticks;
      }
      break;
    }
  }
  const std::int64_t taken = t.finished ? fw_ticks : (t.rows.empty() ? 0 : t.rows.back() + 1);
  const std::int64_t missing =
      taken - static_cast<std::int64_t>(t.rows.size()) - static_cast<std::int64_t>(t.skipped);
  t.lost = missing > 0 ? static_cast<std::uint64_t>(missing) : 0;
  for (const SentSample& s : t.sent) {
    if (s.tick < taken && arrived.count(s.tick) == 0) ++t.damaged;
  }
  return t;
}

// The rows of a capture's log, every column as text (the log reader skips
// `flags`).
struct CsvRows {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int column(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name) return static_cast<int>(i);
    }
    return -1;
  }
};

CsvRows read_rows(const std::string& path) {
  CsvRows out;
  std::ifstream in(path);
  std::string line;
  auto split = [](const std::string& l) {
    std::vector<std::string> f;
    std::stringstream ss(l);
    std::string x;
    while (std::getline(ss, x, ',')) f.push_back(x);
    return f;
  };
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (out.header.empty()) {
      out.header = split(line);
    } else {
      out.rows.push_back(split(line));
    }
  }
  return out;
}

const std::string kRobot = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml";

// 2000 samples: a 1.5 s step at duty 0.5, 1 s of rest, a 1.5 s step at full duty.
constexpr int kSamples = 2000;
const char kExperiment[] =
    "format = \"boram-experiment/1\"\n"
    "experiment = \"torque-speed\"\n"
    "sample_rate_hz = 500\nduration_s = 4\npwm_hz = 31370\n"
    "duties = [0.5, 1.0]\nstep_s = 1.5\nrest_s = 1.0\n";

struct LineCase {
  std::string name;
  std::vector<ScheduledFault> faults;
  std::uint32_t seed = 1;
  int exit_code = 0;
  std::string end = "done";
  std::string message;  // in the stderr line that starts "<warning|error>: <port>: "
  bool damages = true;  // the faults damage frames (not only delay or end the run)
};

std::ostream& operator<<(std::ostream& o, const LineCase& c) { return o << c.name; }

std::vector<ScheduledFault> operator+(std::vector<ScheduledFault> a,
                                      const std::vector<ScheduledFault>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

ScheduledFault at(int tick, LineFault kind, double stall_s = 0) {
  ScheduledFault f;
  f.after_tick = static_cast<std::uint16_t>(tick);
  f.kind = kind;
  f.offset = 7;  // mid-frame
  f.stall_s = stall_s;
  return f;
}

std::vector<LineCase> line_cases() {
  const std::string damage = "frames lost";
  std::vector<LineCase> c;
  c.push_back({"dropped_bytes", random_faults(LineFault::kDropBytes, 8, 11, 150, 1850), 101, 0,
               "done", damage});
  c.push_back({"flipped_bits", random_faults(LineFault::kFlipBits, 8, 12, 150, 1850), 102, 0,
               "done", damage});
  c.push_back({"duplicated_chunks", random_faults(LineFault::kDuplicate, 6, 13, 150, 1850), 103, 0,
               "done", damage});
  c.push_back({"reordered_chunks", random_faults(LineFault::kReorder, 6, 14, 150, 1850), 104, 0,
               "done", damage});
  c.push_back({"garbage_bursts", random_faults(LineFault::kGarbage, 6, 15, 150, 1850), 105, 0,
               "done", damage});
  c.push_back({"all_of_them",
               random_faults(LineFault::kDropBytes, 3, 21, 150, 1850) +
                   random_faults(LineFault::kFlipBits, 3, 22, 160, 1850) +
                   random_faults(LineFault::kDuplicate, 3, 23, 170, 1850) +
                   random_faults(LineFault::kReorder, 3, 24, 180, 1850) +
                   random_faults(LineFault::kGarbage, 3, 25, 190, 1850),
               106, 0, "done", damage});
  // Stalls under capture's 3 s silence limit lose nothing: no message.
  c.push_back({"short_stalls",
               {at(400, LineFault::kStall, 1.0), at(1200, LineFault::kStall, 2.0)},
               107,
               0,
               "done",
               "",
               false});
  // A stall longer than the limit (and than capture's 1 s to stop) ends the
  // run: silent.
  c.push_back({"long_stall",
               {at(1000, LineFault::kStall, 8.0)},
               108,
               1,
               "silent",
               "no data from the firmware for 3 s",
               false});
  c.push_back({"port_vanishes",
               {at(1000, LineFault::kVanish)},
               109,
               1,
               "port-lost",
               "the port went away",
               false});
  c.push_back({"firmware_resets",
               {at(1000, LineFault::kReset)},
               110,
               1,
               "firmware-reset",
               "the firmware restarted mid-run",
               false});
  return c;
}

class FaultyLineCase : public ::testing::TestWithParam<LineCase> {};

TEST_P(FaultyLineCase, LogHoldsExactlyWhatArrivedAndCountsTheRest) {
  const LineCase& lc = GetParam();
  TempDir dir;
  const std::string fw_pty = dir.file("robot.pty"), host_pty = dir.file("line.pty");
  const std::string rig_err = dir.file("simrig.err");
  Simrig rig(
      {"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant", kRobot, "--pty", fw_pty, "--fast"},
      BORAM_SIMRIG_EXE, rig_err);
  ASSERT_EQ(rig.first_line(10), "ready " + fw_pty);
  const pid_t rig_pid = rig.pid();
  FaultyLine line(fw_pty, host_pty, lc.faults, lc.seed, [rig_pid] { kill(rig_pid, SIGUSR1); });
  ASSERT_EQ(line.error(), "");
  const std::string exp = dir.file("ts.toml");
  write_text(exp, kExperiment);
  const std::string log = dir.file("ts.csv");
  RunResult cap = run_boram(
      {"capture", "--port", host_pty, "--experiment", exp, "-o", log, "--params", kRobot});
  const auto ended = FaultyLine::Clock::now();
  line.stop();
  EXPECT_EQ(rig.stop(), 0);
  const LineTruth t = line_truth(line.from_firmware(), line.to_host_before(ended));

  // The relay itself: everything the firmware sent came through whole (a
  // reset cuts at most the frame in flight), every fault was applied, and no
  // damaged piece passes the check by chance (else: another seed).
  const std::string rig_says = read_text(rig_err);
  EXPECT_NE(rig_says.find(", 0 bytes dropped"), std::string::npos) << rig_says;
  EXPECT_NE(
      rig_says.find(lc.end == "firmware-reset" ? ", 1 firmware resets" : ", 0 firmware resets"),
      std::string::npos)
      << rig_says;
  EXPECT_LE(t.firmware_corrupt, lc.end == "firmware-reset" ? 1u : 0u);
  EXPECT_EQ(line.faults_applied(), static_cast<int>(lc.faults.size()));
  EXPECT_EQ(t.forged, 0u);
  ASSERT_GE(t.sent.size(), 900u) << cap.err;
  EXPECT_EQ(t.skipped, 0u);

  // Exit code and message.
  EXPECT_EQ(cap.exit_code, lc.exit_code) << cap.err;
  const std::string level = lc.exit_code == 0 ? "warning: " : "error: ";
  if (!lc.message.empty()) {
    const std::size_t at_line = cap.err.find(level + host_pty + ": ");
    EXPECT_NE(at_line, std::string::npos) << cap.err;
    if (at_line != std::string::npos) {
      const std::string message = cap.err.substr(at_line, cap.err.find('\n', at_line) - at_line);
      EXPECT_NE(message.find(lc.message), std::string::npos) << message;
    }
  } else {
    EXPECT_EQ(cap.err.find("warning:"), std::string::npos) << cap.err;
  }
  EXPECT_EQ(cap.err.find("error:") != std::string::npos, lc.exit_code != 0) << cap.err;

  // The log: valid, its counters what the relay did, its rows exactly the
  // samples that arrived, each as the firmware sent it.
  Log l = read_log(log);
  EXPECT_EQ(l.meta("end").value_or("?"), lc.end);
  EXPECT_EQ(l.meta("samples").value_or("?"), std::to_string(t.rows.size()));
  EXPECT_EQ(l.meta("frames_lost").value_or("?"), std::to_string(t.lost));
  EXPECT_EQ(l.meta("frames_corrupt").value_or("?"), std::to_string(t.corrupt));
  EXPECT_EQ(l.meta("frames_out_of_order").value_or("?"), std::to_string(t.out_of_order));
  EXPECT_EQ(l.meta("frames_skipped").value_or("?"), "0");
  EXPECT_EQ(l.seq, t.rows);
  const CsvRows csv = read_rows(log);
  ASSERT_EQ(csv.rows.size(), l.rows());
  std::map<std::int64_t, const SentSample*> by_tick;
  for (const SentSample& s : t.sent) by_tick[s.tick] = &s;
  const int c_flags = csv.column("flags"), c_seq = csv.column("seq");
  ASSERT_GE(c_flags, 0);
  ASSERT_GE(c_seq, 0);
  int wrong = 0;
  for (std::size_t i = 0; i < l.rows() && wrong < 5; ++i) {
    auto it = by_tick.find(l.seq[i]);
    if (it == by_tick.end()) {
      ADD_FAILURE() << "row " << i << ": seq " << l.seq[i] << " was never sent";
      ++wrong;
      continue;
    }
    const SentSample& s = *it->second;
    const bool same =
        std::fabs(l.t_s[i] - static_cast<double>(s.tick) * t.period_s) < 1e-6 &&
        l.enc_left[i] == s.enc_left && l.enc_right[i] == s.enc_right &&
        std::fabs(l.duty_left[i] - s.sample.duty_left / 255.0) < 1e-5 &&
        std::fabs(l.duty_right[i] - s.sample.duty_right / 255.0) < 1e-5 &&
        l.accel_x[i] == s.sample.accel_x && l.accel_y[i] == s.sample.accel_y &&
        l.gyro[i] == s.sample.gyro &&
        csv.rows[i][static_cast<std::size_t>(c_flags)] == std::to_string(s.sample.flags);
    if (!same) {
      ADD_FAILURE() << "row " << i << " (seq " << l.seq[i] << ") differs from what was sent";
      ++wrong;
    }
  }
  // Complete up to the fault: a run cut short has every sample up to its
  // last row that reached capture intact (checked above through the rows),
  // and that is most of the run up to the fault at tick 1000.
  if (lc.end == "done") {
    EXPECT_TRUE(t.finished);
    EXPECT_EQ(t.rows.size() + t.lost, static_cast<std::size_t>(kSamples));
  } else {
    EXPECT_FALSE(t.finished);
    EXPECT_GE(t.rows.back(), 1000);
  }
  EXPECT_EQ(t.restarted, lc.end == "firmware-reset");
  RunResult fit = run_boram({"fit", "torque-speed", log, "--params", kRobot, "--json"});
  EXPECT_EQ(fit.exit_code, 0) << fit.err;

  // The figures for docs/reliability.md.
  std::cout << "faulty line: " << lc.name << ": " << lc.faults.size() << " faults, " << t.damaged
            << " sample frames damaged, frames_corrupt " << t.corrupt << ", frames_lost " << t.lost
            << ", frames_out_of_order " << t.out_of_order << ", rows " << t.rows.size() << ", end "
            << lc.end << ", exit " << cap.exit_code << "\n";
  // The damage cases damaged something.
  if (lc.damages) {
    EXPECT_GT(t.corrupt + t.out_of_order, 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, FaultyLineCase, ::testing::ValuesIn(line_cases()),
                         [](const ::testing::TestParamInfo<LineCase>& i) { return i.param.name; });

}  // namespace faulty_line_test
}  // namespace boram::testing

#endif
