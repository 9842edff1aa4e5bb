// Physical plausibility: the one table of the ranges a value may take, with
// its unit, used by the parameter-file reader (formats/params.cpp), the experiment
// and scenario readers, and the command-line flags (cli/ranges.hpp). A value
// outside its range is a typo (grams typed as kilograms, a radius in
// millimetres) or nonsense (1e300), never a robot. The ranges are generous: a
// robot ten times the paper's in every direction passes (docs/formats.md,
// "Plausible ranges").
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace boram {

struct PlausibleRange {
  std::string_view quantity;  // a parameter key ("wheel.radius_m") or a flag's quantity
  std::string_view what;      // "a wheel radius"
  std::string_view unit;      // "m"; empty for a dimensionless number
  double min;                 // inclusive unless min_exclusive
  double max;                 // inclusive
  bool min_exclusive = false;
  bool integer = false;  // a whole number (counts, Hz of a timer, baud)
};

// The range of `quantity`, or nullptr when the table has none for it.
const PlausibleRange* plausible_range(std::string_view quantity);

// Why `value` is not plausible for `range`, e.g. "must be between 0.001 m and
// 1 m (a wheel radius)", or nullopt when it is. Non-finite values are never
// plausible. Bounds are printed shortly ({:g}).
std::optional<std::string> implausible(const PlausibleRange& range, double value);

// The same by quantity name; nullopt for a quantity without a range.
std::optional<std::string> implausible(std::string_view quantity, double value);

}  // namespace boram
