// What the fuzz targets share: a property check that stops the fuzzer with a
// message (libFuzzer then saves the input as a crash), and the rule every
// boram::Error must follow (docs/usage.md and docs/reliability.md: it names the file, and
// the line where there is one).
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "onboard/boram_protocol.h"

namespace boram::fuzz {

[[noreturn]] inline void fail(const std::string& what) {
  std::fprintf(stderr, "property violated: %s\n", what.c_str());
  std::abort();
}

inline void check(bool ok, const std::string& what) {
  if (!ok) fail(what);
}

// Lines in `text` as an editor counts them.
inline long line_count(std::string_view text) {
  long n = 0;
  for (char c : text) n += c == '\n';
  return n + (!text.empty() && text.back() != '\n');
}

// `message` starts "NAME:LINE: " with LINE in [1, lines], or "NAME: " and then
// one of `file_level` (the errors about the file as a whole).
template <typename List>
void check_error_names_file(std::string_view message, const std::string& name, long lines,
                            const List& file_level) {
  const std::string m(message);
  check(message.substr(0, name.size() + 1) == name + ":", "error does not name the file: " + m);
  std::string_view rest = message.substr(name.size() + 1);
  if (!rest.empty() && rest.front() >= '0' && rest.front() <= '9') {
    long line = 0;
    while (!rest.empty() && rest.front() >= '0' && rest.front() <= '9' && line < 1000000000) {
      line = line * 10 + (rest.front() - '0');
      rest.remove_prefix(1);
    }
    check(rest.substr(0, 2) == ": ", "no ': ' after the line number: " + m);
    check(line >= 1 && line <= lines, "line " + std::to_string(line) + " outside the file's " +
                                          std::to_string(lines) + " lines: " + m);
    return;
  }
  for (std::string_view what : file_level) {
    if (rest.substr(0, what.size() + 1) == " " + std::string(what)) return;
  }
  fail("error names no line and is not a file-level error: " + m);
}

// The fuzzer's bytes read as numbers (little-endian; zeros past the end).
class FuzzInput {
 public:
  FuzzInput(const std::uint8_t* data, std::size_t n) : data_(data), n_(n) {}
  bool more() const { return pos_ < n_; }
  std::uint8_t u8() { return pos_ < n_ ? data_[pos_++] : 0; }
  std::uint16_t u16() { return static_cast<std::uint16_t>(u8() | (u8() << 8)); }
  std::uint32_t u32() { return u16() | (static_cast<std::uint32_t>(u16()) << 16); }

 private:
  const std::uint8_t* data_;
  std::size_t n_, pos_ = 0;
};

// A sample's fields other than its tick from the input, each within what the
// firmware sends (duties -255..255, 10-bit ADC values).
inline void fill_sample(FuzzInput& in, bp_sample& s) {
  s.enc_left = static_cast<std::int16_t>(in.u16());
  s.enc_right = static_cast<std::int16_t>(in.u16());
  s.duty_left = static_cast<std::int16_t>(in.u16() % 511 - 255);
  s.duty_right = static_cast<std::int16_t>(in.u16() % 511 - 255);
  s.accel_x = in.u16() & 0x3ff;
  s.accel_y = in.u16() & 0x3ff;
  s.gyro = in.u16() & 0x3ff;
  s.flags = in.u8();
}

}  // namespace boram::fuzz
