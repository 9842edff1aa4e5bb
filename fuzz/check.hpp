// What the fuzz targets share: a property check that stops the fuzzer with a
// message (libFuzzer then saves the input as a crash), and the rule every
// boram::Error must follow (../CONTRACT.md section 1: it names the file, and
// the line where there is one).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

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

}  // namespace boram::fuzz
