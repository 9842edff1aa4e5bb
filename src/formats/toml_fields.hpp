// A small checked reader for flat TOML files (experiment and scenario files):
// every error names the file, line, key and value, as parameter files do.
#pragma once

#include <toml++/toml.h>

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace boram {

// A TOML value as the messages quote it: strings in double quotes, numbers
// as fmt writes them, arrays as [a, b].
std::string toml_value_text(const toml::node& node);

enum class Sign { kAny, kPositive, kNonNegative };

// Unknown keys, in parameter, experiment and scenario files alike
// (docs/usage.md, "Common rules"): a typo must not pass. By default an
// unknown key is an error naming the nearest known key; a command given
// --allow-unknown-keys sets this once, before it reads anything, and they
// are then warnings. Process-wide, like the locale.
void set_unknown_keys_allowed(bool allowed);
bool unknown_keys_allowed();

// The name in `known` nearest to `name` (fewest edits), when at most a
// third of it differs; else empty. Used for keys and for commands.
std::string nearest_name(std::string_view name, const std::vector<std::string>& known);

// The unknown keys of one file, `{line, key}` in any order: with unknown
// keys allowed, one warning each in line order ("FILE:LINE: unknown key
// 'KEY' ignored"); else throws boram::Error for the first by line,
// "FILE:LINE: unknown key 'KEY' (did you mean 'NEAR'?); ...".
std::vector<std::string> unknown_key_warnings(const std::string& file,
                                              std::vector<std::pair<int, std::string>> keys,
                                              const std::vector<std::string>& known);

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
  // Warnings for the top-level keys not in `known` (unknown_key_warnings:
  // throws unless unknown keys are allowed).
  std::vector<std::string> unknown_keys(const std::vector<std::string_view>& known) const;

 private:
  std::string name_;
  toml::table table_;
};

}  // namespace boram
