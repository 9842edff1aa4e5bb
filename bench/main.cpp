#include <fmt/core.h>

#include <algorithm>
#include <string>

#include "bench.hpp"

namespace boram::bench {
std::vector<Section>& sections() {
  static std::vector<Section> all;
  return all;
}
}  // namespace boram::bench

int main(int argc, char** argv) {
  auto& all = boram::bench::sections();
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  std::vector<std::string> wanted(argv + 1, argv + argc);
  if (!wanted.empty() && (wanted[0] == "--help" || wanted[0] == "-h" || wanted[0] == "--list")) {
    fmt::print("usage: boram_bench [SECTION...]\nsections:\n");
    for (const auto& s : all) fmt::print("  {:<16} {}\n", s.name, s.description);
    return 0;
  }
  int ran = 0;
  for (const auto& s : all) {
    if (!wanted.empty() && std::find(wanted.begin(), wanted.end(), s.name) == wanted.end())
      continue;
    fmt::print("## {}\n\n", s.name);
    s.run();
    fmt::print("\n");
    ++ran;
  }
  if (ran == 0) {
    fmt::print(stderr, "error: no such section (boram_bench --list)\n");
    return 2;
  }
  return 0;
}
