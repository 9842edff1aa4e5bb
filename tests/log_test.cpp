// Experiment logs: docs/formats.md. Every malformed case names the
// file and line and says what is wrong.
#include "formats/log.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "core/error.hpp"

namespace boram {
namespace log_test {

const char* kLog =
    "# format = boram-log/1\n"
    "# experiment = drop-weight\n"
    "# encoder_cpr = 128\n"
    "# sample_period_s = 0.002\n"
    "# load_mass_kg = 0.059\n"
    "# pulley_radius_m = 0.0293\n"
    "t_s,seq,enc_left,enc_right,duty_left,duty_right,accel_x,accel_y,gyro\n"
    "0.000000,0,0,0,0,0,512,410,512\n"
    "0.002000,1,-3,5,0.5,-1,511,409,513\n"
    "0.004000,2,-7,12,-0.25,1,510,408,514\n";

std::string message_of(const std::string& text) {
  try {
    parse_log(text, "run.csv");
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

std::string with(const std::string& from, const std::string& to) {
  std::string t = kLog;
  auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return t.replace(at, from.size(), to);
}

TEST(Log, ReadsTheContractExample) {
  Log log = parse_log(kLog, "run.csv");
  EXPECT_EQ(log.path, "run.csv");
  EXPECT_EQ(log.experiment, "drop-weight");
  EXPECT_EQ(log.encoder_cpr, 128);
  ASSERT_EQ(log.rows(), 3u);
  EXPECT_DOUBLE_EQ(log.t_s[2], 0.004);
  EXPECT_EQ(log.seq, (std::vector<std::int64_t>{0, 1, 2}));
  EXPECT_EQ(log.enc_left, (std::vector<std::int64_t>{0, -3, -7}));
  EXPECT_EQ(log.enc_right, (std::vector<std::int64_t>{0, 5, 12}));
  EXPECT_EQ(log.duty_left, (std::vector<double>{0, 0.5, -0.25}));
  EXPECT_EQ(log.duty_right, (std::vector<double>{0, -1, 1}));
  EXPECT_EQ(log.gyro, (std::vector<double>{512, 513, 514}));
  EXPECT_EQ(log.header_line, 7);
  EXPECT_DOUBLE_EQ(log.required_meta_number("load_mass_kg"), 0.059);
  EXPECT_EQ(log.meta("experiment"), std::optional<std::string>("drop-weight"));
  EXPECT_EQ(log.meta_number("supply_V"), std::nullopt);
}

TEST(Log, ColumnsInAnyOrderUnknownIgnoredOptionalAbsent) {
  Log log = parse_log(
      "# format = boram-log/1\r\n# experiment = free\r\n# encoder_cpr = 64\r\n"
      "# a comment without an equals sign\r\n"
      "enc_right, extra ,t_s\r\n"
      "4,hello,0.5\r\n"
      "\r\n"
      "-2,x,0.75\r\n"
      "# frames_lost = 3\r\n",
      "run.csv");
  ASSERT_EQ(log.rows(), 2u);
  EXPECT_EQ(log.t_s, (std::vector<double>{0.5, 0.75}));
  EXPECT_EQ(log.enc_right, (std::vector<std::int64_t>{4, -2}));
  EXPECT_TRUE(log.enc_left.empty());
  EXPECT_TRUE(log.seq.empty());
  EXPECT_TRUE(log.duty_left.empty());
  EXPECT_DOUBLE_EQ(log.required_meta_number("frames_lost"), 3);
}

TEST(Log, RoundTripsThroughTheWriter) {
  Log log;
  log.path = "mem";
  log.experiment = "torque-speed";
  log.encoder_cpr = 2048;
  log.set_meta("supply_V", "9.0");
  log.set_meta("pwm_hz", "31370");
  for (int i = 0; i < 1000; ++i) {
    log.t_s.push_back(0.1 + i / 977.0);
    log.seq.push_back(i);
    log.enc_left.push_back(-i * 7 + 3);
    log.duty_left.push_back(std::sin(i * 0.37));
    log.gyro.push_back(512 + (i % 17));
  }
  std::string text = format_log(log);
  Log back = parse_log(text, "mem");
  EXPECT_EQ(back.experiment, log.experiment);
  EXPECT_EQ(back.encoder_cpr, log.encoder_cpr);
  EXPECT_EQ(back.t_s, log.t_s);  // bit-exact
  EXPECT_EQ(back.seq, log.seq);
  EXPECT_EQ(back.enc_left, log.enc_left);
  EXPECT_TRUE(back.enc_right.empty());
  EXPECT_EQ(back.duty_left, log.duty_left);
  EXPECT_TRUE(back.duty_right.empty());
  EXPECT_EQ(back.gyro, log.gyro);
  EXPECT_EQ(back.meta("supply_V"), std::optional<std::string>("9.0"));
  EXPECT_EQ(back.meta("pwm_hz"), std::optional<std::string>("31370"));
  // Written again, the text is the same.
  EXPECT_EQ(format_log(back), text);
}

TEST(Log, WriteLogAndReadLogThroughAFile) {
  Log log = parse_log(kLog, "run.csv");
  std::string path =
      ::testing::TempDir() + "/boram_log_test-" + std::to_string(::getpid()) + ".csv";
  write_log(path, log);
  Log back = read_log(path);
  EXPECT_EQ(back.path, path);
  EXPECT_EQ(back.enc_right, log.enc_right);
  EXPECT_EQ(back.accel_y, log.accel_y);
  std::remove(path.c_str());
}

TEST(Log, WriterRejectsRaggedColumns) {
  Log log = parse_log(kLog, "run.csv");
  log.enc_left.pop_back();
  try {
    format_log(log);
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "run.csv: column 'enc_left' has 2 values for 3 rows");
  }
}

TEST(Log, EmptyFile) {
  EXPECT_EQ(message_of(""), "run.csv: empty file (not a boram log)");
  EXPECT_EQ(message_of("\n\n  \n"), "run.csv: empty file (not a boram log)");
}

TEST(Log, BinaryFile) {
  EXPECT_EQ(message_of(std::string("\x7f"
                                   "ELF\x02\x01\x01",
                                   7)),
            "run.csv: not a text log (binary byte 0x02 at offset 4)");
  std::size_t nul = std::string(kLog).find("0.004000,2") + 5;
  EXPECT_EQ(message_of(with("0.004000,2", std::string("0.004\0", 6))),
            "run.csv: not a text log (binary byte 0x00 at offset " + std::to_string(nul) + ")");
}

TEST(Log, MissingOrUnknownFormat) {
  EXPECT_EQ(message_of(with("# format = boram-log/1\n", "")),
            "run.csv: missing required metadata key 'format' (a '# format = ...' line before "
            "the column header)");
  EXPECT_EQ(message_of(with("boram-log/1", "boram-log/2")),
            "run.csv:1: unknown format 'boram-log/2' (expected boram-log/1)");
}

TEST(Log, MissingOrBadRequiredKeys) {
  EXPECT_EQ(message_of(with("# experiment = drop-weight\n", "")),
            "run.csv: missing required metadata key 'experiment' (a '# experiment = ...' line "
            "before the column header)");
  EXPECT_EQ(message_of(with("# encoder_cpr = 128\n", "")),
            "run.csv: missing required metadata key 'encoder_cpr' (a '# encoder_cpr = ...' line "
            "before the column header)");
  EXPECT_EQ(message_of(with("= drop-weight", "= dropweight")),
            "run.csv:2: unknown experiment 'dropweight' (expected drop-weight, torque-speed, "
            "validation, imu, swing, servo or free)");
  EXPECT_EQ(message_of(with("= 128", "= 12.8")),
            "run.csv:3: encoder_cpr = '12.8' must be a positive integer (counts per wheel "
            "revolution)");
  EXPECT_EQ(message_of(with("= 128", "= 0")),
            "run.csv:3: encoder_cpr = '0' must be a positive integer (counts per wheel "
            "revolution)");
}

TEST(Log, NoHeader) {
  EXPECT_EQ(message_of("# format = boram-log/1\n# experiment = free\n# encoder_cpr = 4\n"),
            "run.csv: no column header (expected a line such as 't_s,seq,enc_left,enc_right,...' "
            "after the metadata)");
}

TEST(Log, MissingRequiredColumns) {
  EXPECT_EQ(message_of(with("t_s,seq", "time,seq")),
            "run.csv:7: missing required column 't_s' in the header");
  EXPECT_EQ(message_of(with("enc_left,enc_right", "el,er")),
            "run.csv:7: missing encoder column in the header (need enc_left or enc_right)");
  EXPECT_EQ(message_of(with("seq,enc_left", "enc_left,enc_left")),
            "run.csv:7: column 'enc_left' appears twice in the header");
  EXPECT_EQ(message_of(with("accel_y,gyro", "accel_y,")),
            "run.csv:7: column 9 of the header has no name");
}

TEST(Log, NonNumbers) {
  EXPECT_EQ(message_of(with("0.002000,1,-3", "0.002000,1,-3x")),
            "run.csv:9: column 'enc_left': '-3x' is not an integer");
  EXPECT_EQ(message_of(with("0.002000,1,-3", "0.002000,1,-3.5")),
            "run.csv:9: column 'enc_left': '-3.5' is not an integer");
  EXPECT_EQ(message_of(with("0.002000,", "0.002s,")),
            "run.csv:9: column 't_s': '0.002s' is not a number");
  EXPECT_EQ(message_of(with("511,409,513", "511,,513")),
            "run.csv:9: column 'accel_y': '' is not a number");
}

TEST(Log, NonFinite) {
  EXPECT_EQ(message_of(with("0.5,-1", "nan,-1")),
            "run.csv:9: column 'duty_left': 'nan' is not finite");
  EXPECT_EQ(message_of(with("511,409,513", "511,409,inf")),
            "run.csv:9: column 'gyro': 'inf' is not finite");
  EXPECT_EQ(message_of(with("0.004000,2", "1e999,2")),
            "run.csv:10: column 't_s': '1e999' is not finite");
}

TEST(Log, TimeMustIncrease) {
  EXPECT_EQ(message_of(with("0.004000,2", "0.002000,2")),
            "run.csv:10: t_s = 0.002000 does not increase (previous row: 0.002)");
  EXPECT_EQ(message_of(with("0.004000,2", "0.001,2")),
            "run.csv:10: t_s = 0.001 does not increase (previous row: 0.002)");
}

TEST(Log, WrongFieldCount) {
  EXPECT_EQ(message_of(with("511,409,513", "511,409")),
            "run.csv:9: 8 fields, expected 9 as in the header (line 7)");
  EXPECT_EQ(message_of(with("511,409,513", "511,409,513,1")),
            "run.csv:9: 10 fields, expected 9 as in the header (line 7)");
}

// A file cut in the middle of its last row (issue 30, item 3) is named as
// truncated, with the last whole row, not as the bad value the cut makes;
// the same bad value on a line that ends with a newline is a bad value.
TEST(Log, AFileCutMidRowIsNamedAsTruncated) {
  const std::string whole = kLog;
  // Cut inside t_s of the last row ("0.004000" -> "0.00": it does not increase).
  const std::string in_time = whole.substr(0, whole.rfind("0.004000") + 4);
  EXPECT_EQ(message_of(in_time),
            "run.csv:10: the file is truncated: it ends in the middle of this row (no newline "
            "after it; as read: t_s = 0.00 does not increase (previous row: 0.002)); the last "
            "whole row is line 9 (t_s = 0.002). Remove line 10 to use the rows before it");
  // Cut just after t_s: an empty field.
  const std::string after_time = whole.substr(0, whole.rfind("0.004000,") + 9);
  EXPECT_EQ(message_of(after_time),
            "run.csv:10: the file is truncated: it ends in the middle of this row (no newline "
            "after it; as read: column 'seq': '' is not an integer); the last whole row is line 9 "
            "(t_s = 0.002). Remove line 10 to use the rows before it");
  // Cut among the fields: too few of them.
  const std::string fields = whole.substr(0, whole.rfind(",408"));
  EXPECT_NE(message_of(fields).find("run.csv:10: the file is truncated: it ends in the middle of "
                                    "this row (no newline after it; as read: 7 fields, expected 9"),
            std::string::npos)
      << message_of(fields);
  // The first row cut: no whole row before it.
  const std::string first = whole.substr(0, whole.find("0.000000,0,") + 5);
  EXPECT_NE(message_of(first).find("there is no whole row before it"), std::string::npos)
      << message_of(first);
  // A whole last row without a final newline reads; a bad value that is not
  // at the end of the file is still a bad value.
  const std::string no_newline = whole.substr(0, whole.size() - 1);
  EXPECT_EQ(parse_log(no_newline, "run.csv").rows(), 3u);
  EXPECT_EQ(message_of(with("0.004000,2", "0.001,2")),
            "run.csv:10: t_s = 0.001 does not increase (previous row: 0.002)");
}

TEST(Log, DutyOutOfRange) {
  EXPECT_EQ(message_of(with("0.5,-1", "1.5,-1")),
            "run.csv:9: column 'duty_left': 1.5 is outside [-1, 1]");
}

TEST(Log, MetadataNumbers) {
  Log log = parse_log(with("= 0.059", "= heavy"), "run.csv");
  try {
    log.required_meta_number("load_mass_kg");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "run.csv:5: metadata 'load_mass_kg' = 'heavy' is not a finite number");
  }
  try {
    log.required_meta_number("supply_V");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "run.csv: missing metadata key 'supply_V' (a '# supply_V = ...' line)");
  }
}

TEST(Log, UnreadableFile) {
  try {
    read_log("/nonexistent/run.csv");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/run.csv: cannot open log: No such file or directory");
  }
  try {
    read_log(BORAM_SOURCE_DIR);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              std::string(BORAM_SOURCE_DIR) + ": cannot read log: not a regular file");
  }
}

}  // namespace log_test
}  // namespace boram
