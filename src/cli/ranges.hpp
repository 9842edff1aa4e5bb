// A flag's value checked against the plausibility table (core/plausible.hpp)
// when the flags are parsed, before any file is read or port opened: a value
// outside its range is a usage error (exit 2) naming the flag, the value and
// the range with its unit.
//
//   sub->add_option("--mass-kg", mass)->check(plausible("load.mass_kg"));
#pragma once

#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <string>
#include <string_view>

#include "core/plausible.hpp"

namespace boram::cli {

inline CLI::Validator plausible(std::string_view quantity) {
  const PlausibleRange* range = plausible_range(quantity);
  if (range == nullptr) throw std::logic_error("no plausible range for " + std::string(quantity));
  std::string unit = range->unit.empty() ? std::string() : " [" + std::string(range->unit) + "]";
  return CLI::Validator(
      [range](std::string& text) {
        double value = 0;
        std::size_t used = 0;
        try {
          value = std::stod(text, &used);
        } catch (const std::exception&) {
          return fmt::format("'{}' is not a number", text);
        }
        if (used != text.size()) return fmt::format("'{}' is not a number", text);
        if (auto why = implausible(*range, value))
          return fmt::format("{} is out of range: {}", text, *why);
        return std::string();
      },
      "NUMBER" + unit);
}

}  // namespace boram::cli
