// A small checked reader for flat TOML files (experiment and scenario files):
// every error names the file, line, key and value, as parameter files do.
#pragma once

#include <toml++/toml.h>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace boram {

// A TOML value as the messages quote it: strings in double quotes, numbers
// as fmt writes them, arrays as [a, b].
std::string toml_value_text(const toml::node& node);

enum class Sign { kAny, kPositive, kNonNegative };

class TomlFields {
 public:
  // Throws boram::Error naming the file for a file that cannot be read or is
  // not TOML.
  static TomlFields load(const std::string& path);
  static TomlFields parse(std::string_view text, const std::string& name);

  const std::string& name() const { return name_; }
  bool has(std::string_view key) const;
  // Typed, checked values (a missing key gives nullopt).
  std::optional<double> number(std::string_view key, Sign sign = Sign::kAny) const;
  std::optional<std::string> string(std::string_view key) const;
  std::optional<std::vector<double>> numbers(std::string_view key, Sign sign = Sign::kAny) const;
  // A number checked against the plausibility table (core/plausible.hpp)
  // under `quantity` ("load.mass_kg"): the key's value must lie in its range.
  // `sign` is checked first, with its own words.
  std::optional<double> plausible_number(std::string_view key, std::string_view quantity,
                                         Sign sign = Sign::kAny) const;
  double required_plausible_number(std::string_view key, std::string_view quantity,
                                   Sign sign = Sign::kAny) const;
  // The required forms throw "FILE: missing required key 'KEY'".
  double required_number(std::string_view key, Sign sign = Sign::kAny) const;
  std::string required_string(std::string_view key) const;
  // "FILE:LINE" of a key that is present, "FILE" otherwise.
  std::string where(std::string_view key) const;
  // "FILE:LINE: key 'KEY' = VALUE: WHY".
  [[noreturn]] void reject(std::string_view key, std::string_view why) const;
  // Warnings for the top-level keys not in `known`.
  std::vector<std::string> unknown_keys(const std::vector<std::string_view>& known) const;

 private:
  std::string name_;
  toml::table table_;
};

}  // namespace boram
