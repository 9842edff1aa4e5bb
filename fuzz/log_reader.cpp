// The log reader (src/formats/log.hpp) on arbitrary text. Either it throws
// boram::Error naming the file and line (or a file-level fault), or it returns
// a log that keeps every promise of docs/formats.md, and that
// format_log writes back to text that reads the same.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

#include "check.hpp"
#include "core/error.hpp"
#include "formats/log.hpp"

namespace {

using boram::fuzz::check;

constexpr std::array<std::string_view, 4> kFileLevel = {
    "empty file", "not a text log", "missing required metadata key", "no column header"};

template <typename T>
void check_column(const std::vector<T>& column, std::size_t rows, const char* name) {
  check(column.empty() || column.size() == rows,
        std::string("column ") + name + " has " + std::to_string(column.size()) + " values for " +
            std::to_string(rows) + " rows");
}

void check_log(const boram::Log& log) {
  const std::size_t n = log.rows();
  check(std::find(boram::kLogExperiments.begin(), boram::kLogExperiments.end(), log.experiment) !=
            boram::kLogExperiments.end(),
        "experiment '" + log.experiment + "'");
  check(log.encoder_cpr > 0, "encoder_cpr not positive");
  check(log.meta("format") == std::string(boram::kLogFormat), "metadata format differs");
  check(log.meta("experiment") == log.experiment, "metadata experiment differs from the log's");
  check(log.meta("encoder_cpr") && std::stol(*log.meta("encoder_cpr")) == log.encoder_cpr,
        "metadata encoder_cpr differs from the log's");
  check(log.metadata.size() == log.metadata_line.size(), "metadata lines");
  for (std::size_t i = 0; i < n; ++i) {
    check(std::isfinite(log.t_s[i]), "t_s not finite");
    if (i > 0) check(log.t_s[i] > log.t_s[i - 1], "t_s not strictly increasing");
  }
  check_column(log.seq, n, "seq");
  check_column(log.enc_left, n, "enc_left");
  check_column(log.enc_right, n, "enc_right");
  check(n == 0 || !log.enc_left.empty() || !log.enc_right.empty(), "rows without an encoder");
  for (const auto* column : {&log.duty_left, &log.duty_right}) {
    check_column(*column, n, "duty");
    for (double d : *column) check(std::isfinite(d) && std::fabs(d) <= 1, "duty outside [-1, 1]");
  }
  for (const auto* column : {&log.accel_x, &log.accel_y, &log.gyro}) {
    check_column(*column, n, "imu");
    for (double v : *column) check(std::isfinite(v), "imu value not finite");
  }
}

// Metadata without the three keys format_log writes first.
std::vector<std::pair<std::string, std::string>> free_metadata(const boram::Log& log) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& kv : log.metadata) {
    if (kv.first != "format" && kv.first != "experiment" && kv.first != "encoder_cpr") {
      out.push_back(kv);
    }
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::string name = "fuzz.csv";
  boram::Log log;
  try {
    log = boram::parse_log(text, name);
  } catch (const boram::Error& e) {
    boram::fuzz::check_error_names_file(e.what(), name, boram::fuzz::line_count(text), kFileLevel);
    return 0;
  }
  check(log.path == name, "path");
  check_log(log);

  // Written back, it reads the same (format_log promises read_log(format_log(x)) == x).
  const std::string again_text = boram::format_log(log);
  boram::Log again;
  try {
    again = boram::parse_log(again_text, "again.csv");
  } catch (const boram::Error& e) {
    boram::fuzz::fail(std::string("format_log wrote a log that does not read: ") + e.what() + "\n" +
                      again_text);
  }
  check(again.experiment == log.experiment && again.encoder_cpr == log.encoder_cpr, "fixed keys");
  check(again.t_s == log.t_s, "t_s after a round trip");
  check(again.seq == log.seq && again.enc_left == log.enc_left && again.enc_right == log.enc_right,
        "integer columns after a round trip");
  check(again.duty_left == log.duty_left && again.duty_right == log.duty_right &&
            again.accel_x == log.accel_x && again.accel_y == log.accel_y && again.gyro == log.gyro,
        "number columns after a round trip");
  check(free_metadata(again) == free_metadata(log), "metadata after a round trip");
  return 0;
}
