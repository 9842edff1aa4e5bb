// The benchmark command's sections. Each bench/*.cpp registers one or more
// sections with a static SectionRegistration; `boram_bench` runs every
// section in name order, `boram_bench NAME...` only those named.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace boram::bench {

struct Options {
  int runs = 50;          // Monte-Carlo runs per table cell
  unsigned seed = 12345;  // of the random phases
  bool quick = false;     // fewer cells and runs (a smoke test)
  bool ablation = false;  // also the variants a design choice was made against
};

struct Section {
  std::string name;
  std::string description;
  std::function<void(const Options&)> run;
};

std::vector<Section>& sections();

struct SectionRegistration {
  SectionRegistration(std::string name, std::string description,
                      std::function<void(const Options&)> run);
};

}  // namespace boram::bench
