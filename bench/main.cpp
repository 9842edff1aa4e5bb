// boram_bench [--runs N] [--seed S] [--quick] [--ablation] [SECTION...]: prints each
// section's table on stdout (see docs/benchmarks.md).
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>

#include "bench.hpp"

namespace boram::bench {

std::vector<Section>& sections() {
  static std::vector<Section> all;
  return all;
}

SectionRegistration::SectionRegistration(std::string name, std::string description,
                                         std::function<void(const Options&)> run) {
  sections().push_back({std::move(name), std::move(description), std::move(run)});
}

}  // namespace boram::bench

int main(int argc, char** argv) {
  using namespace boram::bench;
  Options options;
  std::vector<std::string> wanted;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) {
      options.runs = std::max(2, std::atoi(argv[++i]));
    } else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc) {
      options.seed = static_cast<unsigned>(std::strtoul(argv[++i], nullptr, 10));
    } else if (!std::strcmp(argv[i], "--quick")) {
      options.quick = true;
    } else if (!std::strcmp(argv[i], "--ablation")) {
      options.ablation = true;
    } else if (!std::strcmp(argv[i], "--help") || argv[i][0] == '-') {
      fmt::print(
          "usage: boram_bench [--runs N] [--seed S] [--quick] [--ablation] "
          "[SECTION...]\nsections:\n");
      for (const Section& s : sections()) fmt::print("  {:<16} {}\n", s.name, s.description);
      return std::strcmp(argv[i], "--help") ? 2 : 0;
    } else {
      wanted.emplace_back(argv[i]);
    }
  }
  auto& all = sections();
  std::sort(all.begin(), all.end(),
            [](const Section& a, const Section& b) { return a.name < b.name; });
  for (const std::string& w : wanted) {
    if (std::none_of(all.begin(), all.end(), [&](const Section& s) { return s.name == w; })) {
      fmt::print(stderr, "error: no benchmark section '{}'\n", w);
      return 2;
    }
  }
  for (const Section& s : all) {
    if (!wanted.empty() && std::find(wanted.begin(), wanted.end(), s.name) == wanted.end())
      continue;
    fmt::print("== {}: {}\n", s.name, s.description);
    auto start = std::chrono::steady_clock::now();
    const std::clock_t cpu = std::clock();
    s.run(options);
    fmt::print("({} took {:.1f} s wall, {:.1f} s CPU)\n\n", s.name,
               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
               static_cast<double>(std::clock() - cpu) / CLOCKS_PER_SEC);
  }
  return 0;
}
