// Experiment logs (CSV, docs/formats.md): the reader every command
// uses and the writer beside it (capture, synthetic data). Columns are found
// by name in any order; unknown columns are ignored.
//
// Interface agreed between the modules that read and write logs; the reader
// and writer live in log.cpp.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace boram {

inline constexpr std::string_view kLogFormat = "boram-log/1";

// The values the `experiment` metadata key may take (docs/formats.md); the
// reader refuses any other.
inline constexpr std::array<std::string_view, 7> kLogExperiments = {
    "drop-weight", "torque-speed", "validation", "imu", "swing", "servo", "free"};

struct Log {
  std::string path;  // for messages ("<memory>" when parsed from text)
  // `# key = value` lines before the column header, in file order.
  std::vector<std::pair<std::string, std::string>> metadata;
  // The line of each metadata entry in its file (0 when set in memory), for
  // messages; parallel to `metadata`.
  std::vector<int> metadata_line;
  int header_line = 0;     // the line of the column header (0 when built in memory)
  std::string experiment;  // one of kLogExperiments
  int encoder_cpr = 0;

  // One entry per row. A column absent from the file is empty here.
  std::vector<double> t_s;                        // required, strictly increasing
  std::vector<std::int64_t> seq;                  // frame sequence numbers
  std::vector<std::int64_t> enc_left, enc_right;  // cumulative counts (at least one present)
  std::vector<double> duty_left, duty_right;      // signed, [-1, 1]
  std::vector<double> accel_x, accel_y, gyro;     // raw 10-bit ADC counts
  // Optional: A5's raw 10-bit counts, the back-emf divider of a drop-weight
  // run (docs/drop-weight.md, "Measuring K from the back-emf").
  std::vector<double> emf_adc;

  std::size_t rows() const { return t_s.size(); }
  // Metadata lookups. The required forms throw boram::Error naming the file
  // and key (missing, or not a finite number).
  std::optional<std::string> meta(std::string_view key) const;
  std::optional<double> meta_number(std::string_view key) const;
  double required_meta_number(std::string_view key) const;
  // "FILE:LINE" of `key`'s metadata line, for messages; the file alone when
  // the key is absent or was set in memory.
  std::string meta_where(std::string_view key) const;
  // Sets or replaces a metadata value (kept in file order).
  void set_meta(const std::string& key, const std::string& value);
};

// Reads a log; throws boram::Error naming the file and line for: an empty or
// binary file, a missing or unknown `format`, a missing `experiment` or
// `encoder_cpr`, a missing `t_s` or encoder column, a non-number or non-finite
// value, a time that does not increase, a row with the wrong number of fields,
// a duty outside [-1, 1], a repeated column name, `format`, `experiment` or
// `encoder_cpr` after the header. A number too small for a double ("1e-400")
// reads as zero; one too large ("1e999") is not finite.
// Blank lines are skipped. `#` lines before the header without `=` are
// comments; `# key = value` lines after the rows (e.g. a capture's closing
// `frames_lost`) are appended to the metadata.
Log read_log(const std::string& path);
Log parse_log(std::string_view text, const std::string& name);

// For a log whose metadata `end` (written by `boram capture`) is not `done`
// (port-lost, silent, firmware-reset, firmware-error, interrupted, or still
// `running`: the capture was killed), the warning every command that fits or
// uses it prints: how the run ended, where its rows stop against the
// duration asked for, and which torque-speed steps or validation segments
// are missing or cut short. nullopt for a log that ended `done` or has no
// `end` (a synthetic or hand-made log).
std::optional<std::string> incomplete_run_warning(const Log& log);

// The text of a log: metadata (format, experiment and encoder_cpr first), the
// header, then the rows of every non-empty column. read_log(format_log(x))
// gives x back.
std::string format_log(const Log& log);
// Writes the log whole or not at all (formats/atomic_file.hpp).
void write_log(const std::string& path, const Log& log);

}  // namespace boram
