// Parameter files (TOML, docs/formats.md): reading, validation and
// layering. Each file is checked on its own (types, signs, finiteness, known
// keys); a key in a later file overrides the same key in an earlier one, and
// every value remembers the file and line it came from, so that an error about
// it can name them.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "core/robot.hpp"

namespace boram {

inline constexpr std::string_view kParamsFormat = "boram-params/1";

// One value of a parameter file, flattened: "motor.resistance_ohm".
struct ParamEntry {
  std::string key;
  std::variant<double, std::string, bool, std::vector<double>> value;
  std::string file;
  int line = 0;
};

class ParamSet {
 public:
  // Reads and layers the files in order. Throws boram::Error naming the file,
  // line, key and value for anything the contract rejects; unknown keys are
  // collected in warnings().
  static ParamSet load(const std::vector<std::string>& paths);
  // Parses one file's text; `name` stands for the file in messages.
  static ParamSet parse(std::string_view text, const std::string& name);

  // Layers `later` on top of this set.
  void merge(const ParamSet& later);

  bool has(std::string_view key) const;
  const ParamEntry* find(std::string_view key) const;
  // The value of a required numeric key; throws boram::Error naming the
  // files when it is missing.
  double number(std::string_view key) const;
  std::optional<double> optional_number(std::string_view key) const;
  std::optional<std::string> optional_string(std::string_view key) const;
  std::optional<bool> optional_bool(std::string_view key) const;
  // "robot.toml:12" for a key that is present, the file list otherwise.
  std::string where(std::string_view key) const;
  // The files read, in order, joined by ", ".
  std::string files() const;

  // Every value after layering, sorted by key.
  const std::vector<ParamEntry>& entries() const { return entries_; }
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  std::vector<ParamEntry> entries_;  // sorted by key
  std::vector<std::string> files_;
  std::vector<std::string> warnings_;
};

// The robot of docs/formats.md; every key but gravity (default
// 9.81 m/s^2) is required. Throws boram::Error naming a missing key.
RobotParams robot_params(const ParamSet& params);

// environment.gravity_m_s2, or its default (kStandardGravity_m_s2).
double gravity_m_s2(const ParamSet& params);

// The balancing firmware has no supply measurement, and the battery runs
// from drive.supply_V down to drive.supply_min_V as it discharges. Its
// saturation and drive inverse take the geometric middle of that range,
// sqrt(V_min V), at which the voltage the motors get is within
// sqrt(V / V_min) of the one asked for at any charge, either way: the
// smallest worst-case error of the loop's gain (docs/balancing.md, "The
// supply the firmware assumes"). drive.supply_min_V defaults to this share of
// drive.supply_V: six 1.5 V cells at 1.4 V each (8.4 of 9 V), an alkaline
// pack part-way through its charge or a NiMH pack near its nominal voltage.
inline constexpr double kDefaultSupplyMinFraction = 8.4 / 9.0;
// drive.supply_min_V, or its default share of drive.supply_V; and the
// supply the firmware assumes, sqrt(that x drive.supply_V). Both throw
// boram::Error naming both keys when drive.supply_min_V is above
// drive.supply_V.
double supply_min_V(const ParamSet& params);
double controller_supply_V(const ParamSet& params);

}  // namespace boram
