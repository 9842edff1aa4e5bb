// Scenario files for `boram simulate` (TOML, docs/simulation.md): every key
// optional, the default being the BoRam paper's section 10.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "core/closed_loop.hpp"

namespace boram {

inline constexpr std::string_view kScenarioFormat = "boram-scenario/1";

struct ScenarioFile {
  Scenario scenario;
  std::vector<std::string> warnings;
};

// Throws boram::Error naming the file, line, key and value.
ScenarioFile read_scenario(const std::string& path);
ScenarioFile parse_scenario(std::string_view text, const std::string& name);

}  // namespace boram
