// Experiment logs (CSV, docs/formats.md). Numbers are parsed with
// std::from_chars over one buffer holding the whole file: no streams, no
// per-field allocation, so a million-row log reads in a fraction of a second.
#include "formats/log.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <locale.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "core/error.hpp"
#include "formats/atomic_file.hpp"

namespace boram {
namespace {

enum Column : int {
  kT,
  kSeq,
  kEncLeft,
  kEncRight,
  kDutyLeft,
  kDutyRight,
  kAccelX,
  kAccelY,
  kGyro,
  kEmfAdc,
  kColumnCount,
  kIgnored = -1,
};

constexpr std::array<std::string_view, kColumnCount> kColumnNames = {
    "t_s",        "seq",     "enc_left", "enc_right", "duty_left",
    "duty_right", "accel_x", "accel_y",  "gyro",      "emf_adc"};

constexpr bool is_integer_column(int c) { return c == kSeq || c == kEncLeft || c == kEncRight; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

// Parses the whole of `s` as a double; nullopt when it is not a number.
// Out of range, a number too large ("1e999") parses as infinity, so that it
// is reported as non-finite rather than as a non-number, and one too small
// ("1e-400") as the nearest double, a signed zero: from_chars reports both as
// out of range; strtod in the C locale (the syntax is already checked) tells
// them apart and rounds.
std::optional<double> parse_double(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return std::nullopt;
  double value = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (ptr != s.data() + s.size()) return std::nullopt;
  if (ec == std::errc::result_out_of_range) {
    static const locale_t c_locale = ::newlocale(LC_ALL_MASK, "C", locale_t{});
    const std::string text(s);
    return ::strtod_l(text.c_str(), nullptr, c_locale);
  }
  if (ec != std::errc()) return std::nullopt;
  return value;
}

std::optional<std::int64_t> parse_int(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return std::nullopt;
  std::int64_t value = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  return value;
}

// "# key = value" -> {key, value}; nullopt for a plain comment.
std::optional<std::pair<std::string_view, std::string_view>> split_meta(std::string_view line) {
  line.remove_prefix(1);  // '#'
  auto eq = line.find('=');
  if (eq == std::string_view::npos) return std::nullopt;
  std::string_view key = trim(line.substr(0, eq));
  if (key.empty()) return std::nullopt;
  return std::make_pair(key, trim(line.substr(eq + 1)));
}

class Parser {
 public:
  Parser(std::string_view text, const std::string& name) : text_(text) { log_.path = name; }

  Log run() {
    check_text();
    std::size_t pos = 0;
    bool have_header = false;
    while (pos < text_.size()) {
      std::size_t end = text_.find('\n', pos);
      unterminated_ = end == std::string_view::npos;
      if (end == std::string_view::npos) end = text_.size();
      std::string_view line = text_.substr(pos, end - pos);
      pos = end + 1;
      ++line_;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      std::string_view content = trim(line);
      if (content.empty()) continue;
      if (content.front() == '#') {
        read_meta(content, have_header);
        continue;
      }
      if (!have_header) {
        check_metadata();
        read_header(content);
        reserve(pos);
        have_header = true;
        continue;
      }
      read_row(line);
      last_row_line_ = line_;
      last_row_t_ = log_.t_s.back();
    }
    if (!have_header) {
      check_metadata();
      throw Error(
          fmt::format("{}: no column header (expected a line such as "
                      "'t_s,seq,enc_left,enc_right,...' after the metadata)",
                      log_.path));
    }
    return std::move(log_);
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    if (unterminated_ && in_row_) {
      // The last line, with no newline after it, does not read as a row:
      // the file was cut in the middle of one (a copy or a disk that ran
      // out, a writer killed), not a bad value.
      const std::string last_whole =
          last_row_line_ > 0
              ? fmt::format("the last whole row is line {} (t_s = {})", last_row_line_, last_row_t_)
              : std::string("there is no whole row before it");
      throw Error(fmt::format(
          "{}:{}: the file is truncated: it ends in the middle of this row (no newline after it; "
          "as read: {}); {}. Remove line {} to use the rows before it",
          log_.path, line_, why, last_whole, line_));
    }
    throw Error(fmt::format("{}:{}: {}", log_.path, line_, why));
  }

  void check_text() const {
    if (trim(text_).find_first_not_of("\r\n \t") == std::string_view::npos) {
      throw Error(fmt::format("{}: empty file (not a boram log)", log_.path));
    }
    // A NUL or other control byte means a binary file, not a log.
    std::size_t scan = std::min<std::size_t>(text_.size(), 1 << 16);
    for (std::size_t i = 0; i < scan; ++i) {
      auto c = static_cast<unsigned char>(text_[i]);
      if (c < 0x20 && c != '\n' && c != '\r' && c != '\t') {
        throw Error(
            fmt::format("{}: not a text log (binary byte 0x{:02x} at offset {})", log_.path, c, i));
      }
    }
    if (std::memchr(text_.data(), '\0', text_.size()) != nullptr) {
      throw Error(fmt::format("{}: not a text log (contains a NUL byte)", log_.path));
    }
  }

  void read_meta(std::string_view content, bool after_header) {
    auto kv = split_meta(content);
    if (!kv) return;  // a comment
    auto [key, value] = *kv;
    if (after_header && (key == "format" || key == "experiment" || key == "encoder_cpr")) {
      // The rows were read under the values before the header.
      fail(
          fmt::format("'{}' after the column header (line {}): format, experiment and "
                      "encoder_cpr belong before it",
                      key, log_.header_line));
    }
    if (!after_header) {
      if (key == "format" && value != kLogFormat) {
        fail(fmt::format("unknown format '{}' (expected {})", value, kLogFormat));
      }
      if (key == "experiment") {
        if (std::find(kLogExperiments.begin(), kLogExperiments.end(), value) ==
            kLogExperiments.end()) {
          fail(fmt::format(
              "unknown experiment '{}' (expected drop-weight, torque-speed, validation, imu, "
              "swing, servo or free)",
              value));
        }
        log_.experiment = std::string(value);
      }
      if (key == "encoder_cpr") {
        auto cpr = parse_int(value);
        if (!cpr || *cpr <= 0 || *cpr > (1 << 30)) {
          fail(
              fmt::format("encoder_cpr = '{}' must be a positive integer (counts per wheel "
                          "revolution)",
                          value));
        }
        log_.encoder_cpr = static_cast<int>(*cpr);
      }
    }
    std::string k(key);
    for (std::size_t i = 0; i < log_.metadata.size(); ++i) {
      if (log_.metadata[i].first == k) {
        log_.metadata[i].second = std::string(value);
        log_.metadata_line[i] = line_;
        return;
      }
    }
    log_.metadata.emplace_back(std::move(k), std::string(value));
    log_.metadata_line.push_back(line_);
  }

  void check_metadata() const {
    for (std::string_view key : {"format", "experiment", "encoder_cpr"}) {
      if (!log_.meta(key)) {
        throw Error(
            fmt::format("{}: missing required metadata key '{}' (a '# {} = ...' line "
                        "before the column header)",
                        log_.path, key, key));
      }
    }
  }

  void read_header(std::string_view content) {
    log_.header_line = line_;
    std::size_t start = 0;
    while (true) {
      std::size_t comma = content.find(',', start);
      std::string_view name = trim(
          content.substr(start, comma == std::string_view::npos ? content.npos : comma - start));
      if (name.empty())
        fail(fmt::format("column {} of the header has no name", columns_.size() + 1));
      int id = kIgnored;
      for (int c = 0; c < kColumnCount; ++c) {
        if (kColumnNames[c] == name) id = c;
      }
      if (std::find(names_.begin(), names_.end(), name) != names_.end()) {
        fail(fmt::format("column '{}' appears twice in the header", name));
      }
      names_.push_back(name);
      columns_.push_back(id);
      if (id != kIgnored) present_[id] = true;
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (!present_[kT]) fail("missing required column 't_s' in the header");
    if (!present_[kEncLeft] && !present_[kEncRight]) {
      fail("missing encoder column in the header (need enc_left or enc_right)");
    }
  }

  void reserve(std::size_t from) {
    auto rows =
        static_cast<std::size_t>(std::count(
            text_.begin() + static_cast<long>(std::min(from, text_.size())), text_.end(), '\n')) +
        1;
    for (int c = 0; c < kColumnCount; ++c) {
      if (!present_[c]) continue;
      if (is_integer_column(c)) {
        ints(c).reserve(rows);
      } else {
        doubles(c).reserve(rows);
      }
    }
  }

  std::vector<std::int64_t>& ints(int c) {
    return c == kSeq ? log_.seq : c == kEncLeft ? log_.enc_left : log_.enc_right;
  }
  std::vector<double>& doubles(int c) {
    switch (c) {
      case kT:
        return log_.t_s;
      case kDutyLeft:
        return log_.duty_left;
      case kDutyRight:
        return log_.duty_right;
      case kAccelX:
        return log_.accel_x;
      case kAccelY:
        return log_.accel_y;
      case kEmfAdc:
        return log_.emf_adc;
      default:
        return log_.gyro;
    }
  }

  void read_row(std::string_view line) {
    in_row_ = true;
    std::size_t start = 0;
    std::size_t field = 0;
    const std::size_t n = columns_.size();
    while (true) {
      std::size_t comma = line.find(',', start);
      std::size_t stop = comma == std::string_view::npos ? line.size() : comma;
      if (field < n && columns_[field] != kIgnored) {
        read_field(columns_[field], trim(line.substr(start, stop - start)));
      }
      ++field;
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (field != n) {
      fail(fmt::format("{} fields, expected {} as in the header (line {})", field, n,
                       log_.header_line));
    }
    in_row_ = false;
  }

  void read_field(int c, std::string_view s) {
    std::string_view name = kColumnNames[c];
    if (is_integer_column(c)) {
      auto v = parse_int(s);
      if (!v) fail(fmt::format("column '{}': '{}' is not an integer", name, s));
      ints(c).push_back(*v);
      return;
    }
    auto v = parse_double(s);
    if (!v) fail(fmt::format("column '{}': '{}' is not a number", name, s));
    if (!std::isfinite(*v)) fail(fmt::format("column '{}': '{}' is not finite", name, s));
    if (c == kT && !log_.t_s.empty() && !(*v > log_.t_s.back())) {
      fail(fmt::format("t_s = {} does not increase (previous row: {})", s, log_.t_s.back()));
    }
    if ((c == kDutyLeft || c == kDutyRight) && std::fabs(*v) > 1) {
      fail(fmt::format("column '{}': {} is outside [-1, 1]", name, s));
    }
    if (c == kEmfAdc && (*v < 0 || *v > 1023 || *v != std::floor(*v))) {
      fail(fmt::format("column '{}': {} is not a 10-bit ADC count (0..1023)", name, s));
    }
    doubles(c).push_back(*v);
  }

  std::string_view text_;
  Log log_;
  int line_ = 0;
  bool unterminated_ = false;  // the line being read is the last, with no newline after it
  bool in_row_ = false;        // a row is being read
  int last_row_line_ = 0;      // the line of the last row read whole
  double last_row_t_ = 0;      // and its t_s
  std::vector<std::string_view> names_;
  std::vector<int> columns_;  // per header position: Column, or kIgnored
  std::array<bool, kColumnCount> present_{};
};

// The file mapped read-only into memory: no copy of a large log.
class MappedFile {
 public:
  explicit MappedFile(const std::string& path) {
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw Error(fmt::format("{}: cannot open log: {}", path, std::strerror(errno)));
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
      int err = errno;
      ::close(fd);
      throw Error(fmt::format("{}: cannot read log: {}", path, std::strerror(err)));
    }
    if (!S_ISREG(st.st_mode)) {
      ::close(fd);
      throw Error(fmt::format("{}: cannot read log: not a regular file", path));
    }
    size_ = static_cast<std::size_t>(st.st_size);
    if (size_ > 0) {
      void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
      if (p == MAP_FAILED) {
        int err = errno;
        ::close(fd);
        throw Error(fmt::format("{}: cannot read log: {}", path, std::strerror(err)));
      }
      data_ = static_cast<const char*>(p);
    }
    ::close(fd);
  }
  ~MappedFile() {
    if (data_ != nullptr) ::munmap(const_cast<char*>(data_), size_);
  }
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  std::string_view text() const { return {data_ == nullptr ? "" : data_, size_}; }

 private:
  const char* data_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace

std::optional<std::string> Log::meta(std::string_view key) const {
  for (const auto& [k, v] : metadata) {
    if (k == key) return v;
  }
  return std::nullopt;
}

std::optional<double> Log::meta_number(std::string_view key) const {
  for (std::size_t i = 0; i < metadata.size(); ++i) {
    if (metadata[i].first != key) continue;
    auto v = parse_double(trim(metadata[i].second));
    if (!v || !std::isfinite(*v)) {
      throw Error(fmt::format("{}: metadata '{}' = '{}' is not a finite number", meta_where(key),
                              key, metadata[i].second));
    }
    return v;
  }
  return std::nullopt;
}

std::string Log::meta_where(std::string_view key) const {
  for (std::size_t i = 0; i < metadata.size(); ++i) {
    if (metadata[i].first == key && i < metadata_line.size() && metadata_line[i] > 0) {
      return fmt::format("{}:{}", path, metadata_line[i]);
    }
  }
  return path;
}

double Log::required_meta_number(std::string_view key) const {
  if (auto v = meta_number(key)) return *v;
  throw Error(fmt::format("{}: missing metadata key '{}' (a '# {} = ...' line)", path, key, key));
}

void Log::set_meta(const std::string& key, const std::string& value) {
  metadata_line.resize(metadata.size(), 0);
  for (auto& [k, v] : metadata) {
    if (k == key) {
      v = value;
      return;
    }
  }
  metadata.emplace_back(key, value);
  metadata_line.push_back(0);
}

Log parse_log(std::string_view text, const std::string& name) { return Parser(text, name).run(); }

Log read_log(const std::string& path) {
  MappedFile file(path);
  return parse_log(file.text(), path);
}

namespace {

// A comma-separated list of numbers in the metadata; empty when absent or
// not all numbers.
std::vector<double> meta_numbers(const Log& log, std::string_view key) {
  std::vector<double> out;
  const std::optional<std::string> text = log.meta(key);
  if (!text) return out;
  std::string_view rest = *text;
  while (!rest.empty()) {
    const std::size_t comma = rest.find(',');
    const std::optional<double> v = parse_double(trim(rest.substr(0, comma)));
    if (!v || !std::isfinite(*v)) return {};
    out.push_back(*v);
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
  return out;
}

std::optional<double> meta_finite(const Log& log, std::string_view key) {
  const std::vector<double> v = meta_numbers(log, key);
  if (v.size() != 1) return std::nullopt;
  return v[0];
}

std::string end_reason(const std::string& end) {
  if (end == "port-lost") return "the port went away";
  if (end == "silent") return "the firmware fell silent";
  if (end == "firmware-reset") return "the firmware restarted mid-run";
  if (end == "firmware-error") return "the firmware stopped the run with an error";
  if (end == "interrupted") return "the capture was interrupted (Ctrl-C)";
  if (end == "running") return "the capture was killed mid-run";
  return "the run ended early";
}

// "2" or "2 to 4".
std::string span(std::size_t first, std::size_t last) {
  return first == last ? fmt::format("{}", first) : fmt::format("{} to {}", first, last);
}

}  // namespace

std::optional<std::string> incomplete_run_warning(const Log& log) {
  const std::optional<std::string> end_value = log.meta("end");
  if (!end_value) return std::nullopt;
  const std::string end(trim(*end_value));
  if (end == "done") return std::nullopt;
  const std::string where = log.meta_where("end");
  const double last_t = log.rows() > 0 ? log.t_s.back() : 0.0;
  // The run as asked for: its steps (torque-speed) or segments (validation).
  const std::vector<double> duties = meta_numbers(log, "duties");
  std::vector<std::pair<double, double>> parts;  // [start, end) of each step or segment
  std::string part_name;
  if (log.experiment == "torque-speed") {
    const std::optional<double> step = meta_finite(log, "step_s");
    const double rest = meta_finite(log, "rest_s").value_or(0.0);
    if (step && *step > 0) {
      for (std::size_t i = 0; i < duties.size(); ++i) {
        const double t0 = static_cast<double>(i) * (*step + rest);
        parts.emplace_back(t0, t0 + *step);
      }
      part_name = "step";
    }
  } else if (log.experiment == "validation") {
    const std::vector<double> segments = meta_numbers(log, "segment_s");
    double t0 = 0;
    for (const double d : segments) {
      parts.emplace_back(t0, t0 + d);
      t0 += d;
    }
    part_name = "segment";
  }
  std::optional<double> duration = meta_finite(log, "duration_s");
  if (!duration && !parts.empty()) duration = parts.back().second;
  std::string text = fmt::format("{}: the run did not end as 'done' but as '{}' ({}): ", where, end,
                                 end_reason(end));
  if (log.rows() == 0) {
    text += "it has no rows";
  } else if (duration && *duration > 0) {
    text +=
        fmt::format("its rows stop at t_s = {:.4g} s of the {:.4g} s asked for ({:.4g} s missing)",
                    last_t, *duration, std::max(0.0, *duration - last_t));
  } else {
    text += fmt::format("its rows stop at t_s = {:.4g} s", last_t);
  }
  // The sample period: a part that ends within one of the last row is whole.
  const double period = meta_finite(log, "sample_period_s").value_or(0.0);
  std::size_t first_missing = parts.size();
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (parts[i].second > last_t + period + 1e-9) {
      first_missing = i;
      break;
    }
  }
  if (first_missing < parts.size()) {
    std::string values;
    for (std::size_t i = first_missing; i < parts.size() && i < duties.size(); ++i) {
      values += fmt::format("{}{:g}", values.empty() ? "" : ", ", duties[i]);
    }
    const bool cut = parts[first_missing].first < last_t;
    text += fmt::format(
        "; {} {} of {} ({} {}) {} missing{}", part_name + "s",
        span(first_missing + 1, parts.size()), parts.size(),
        parts.size() - first_missing == 1 ? "duty" : "duties", values,
        parts.size() - first_missing == 1 ? "is" : "are",
        cut ? fmt::format(" ({} {} cut short)", part_name, first_missing + 1) : std::string());
  }
  text += "; what follows uses the rows there are";
  return text;
}

std::string format_log(const Log& log) {
  fmt::memory_buffer out;
  auto it = std::back_inserter(out);
  fmt::format_to(it, "# format = {}\n# experiment = {}\n# encoder_cpr = {}\n", kLogFormat,
                 log.experiment, log.encoder_cpr);
  for (const auto& [k, v] : log.metadata) {
    if (k == "format" || k == "experiment" || k == "encoder_cpr") continue;
    fmt::format_to(it, "# {} = {}\n", k, v);
  }
  const std::size_t n = log.rows();
  auto check = [&](std::size_t size, std::string_view name) {
    if (size != 0 && size != n) {
      throw Error(
          fmt::format("{}: column '{}' has {} values for {} rows", log.path, name, size, n));
    }
    return size != 0;
  };
  const std::array<const std::vector<std::int64_t>*, 3> int_cols = {&log.seq, &log.enc_left,
                                                                    &log.enc_right};
  constexpr std::size_t kDbl = 6;
  const std::array<const std::vector<double>*, kDbl> dbl_cols = {
      &log.duty_left, &log.duty_right, &log.accel_x, &log.accel_y, &log.gyro, &log.emf_adc};
  std::array<bool, 3> has_int{};
  std::array<bool, kDbl> has_dbl{};
  for (std::size_t c = 0; c < 3; ++c) has_int[c] = check(int_cols[c]->size(), kColumnNames[1 + c]);
  for (std::size_t c = 0; c < kDbl; ++c) {
    has_dbl[c] = check(dbl_cols[c]->size(), kColumnNames[4 + c]);
  }
  if (n == 0) has_int[1] = true;  // an empty log still names an encoder column
  if (!has_int[1] && !has_int[2]) {
    throw Error(fmt::format("{}: a log needs enc_left or enc_right", log.path));
  }
  fmt::format_to(it, "t_s");
  for (std::size_t c = 0; c < 3; ++c) {
    if (has_int[c]) fmt::format_to(it, ",{}", kColumnNames[1 + c]);
  }
  for (std::size_t c = 0; c < kDbl; ++c) {
    if (has_dbl[c]) fmt::format_to(it, ",{}", kColumnNames[4 + c]);
  }
  out.push_back('\n');
  for (std::size_t i = 0; i < n; ++i) {
    // "{}" is the shortest text that reads back to the same double.
    fmt::format_to(it, "{}", log.t_s[i]);
    for (std::size_t c = 0; c < 3; ++c) {
      if (has_int[c]) fmt::format_to(it, ",{}", (*int_cols[c])[i]);
    }
    for (std::size_t c = 0; c < kDbl; ++c) {
      if (has_dbl[c]) fmt::format_to(it, ",{}", (*dbl_cols[c])[i]);
    }
    out.push_back('\n');
  }
  return fmt::to_string(out);
}

void write_log(const std::string& path, const Log& log) {
  write_file_atomically(path, format_log(log));
}

}  // namespace boram
