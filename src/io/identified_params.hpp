// The identified-values parameter file: what the fits identified (K and R
// from `boram fit torque-speed`, J and tau_f from `boram fit drop-weight`,
// all four from `boram fit joint`), with their standard deviations and
// provenance, in a parameter file of its own (../CONTRACT.md section 2) that
// the user layers after the robot file:
//   boram gains robot.toml identified.toml
// Each fit updates only its own keys: the other keys of an existing file are
// kept (its comments are not).
#pragma once

#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace boram {

// One value to set: a full key ("motor.resistance_ohm") and a number or text.
struct ParamUpdate {
  std::string key;
  std::variant<double, std::string> value;
};

// The text of the parameter file `existing` (may be empty: a new file) with
// `updates` set. Throws boram::Error naming `name` when `existing` is not a
// valid parameter file, or when the result would not be one.
std::string updated_params_text(const std::string& existing, const std::string& name,
                                const std::vector<ParamUpdate>& updates);

// Reads `path` if it exists, applies `updates`, writes the file whole or not
// at all (io/atomic_file.hpp).
void update_params_file(const std::string& path, const std::vector<ParamUpdate>& updates);

}  // namespace boram
