// boram_bench: timing and accuracy tables (a command printing tables, not a
// test). Each bench/*.cpp registers sections; `boram_bench [SECTION...]` runs
// the named ones (all by default) and prints their tables on stdout.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace boram::bench {

struct Section {
  std::string name;
  std::string description;
  std::function<void()> run;
};

std::vector<Section>& sections();

struct RegisterSection {
  RegisterSection(std::string name, std::string description, std::function<void()> run) {
    sections().push_back({std::move(name), std::move(description), std::move(run)});
  }
};

}  // namespace boram::bench
