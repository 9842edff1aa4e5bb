// Files of identified parameters: what `boram fit ... --write-params FILE`
// writes. Identified values never go into the user's hand-written parameter
// file; they go to a file of their own that the user layers after it
// (`boram gains robot.toml identified.toml`, a later file overriding an
// earlier one, docs/formats.md). Each fit owns some keys (drop-weight:
// motor.inertia_kgm2, motor.friction_torque_Nm,
// motor.viscous_friction_Nm_s_per_rad and their _stddev) and one
// provenance table ([provenance.drop_weight]); several fits can share one
// file, each updating only what it owns.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

namespace boram {

struct IdentifiedUpdate {
  // Full keys and values: {"motor.inertia_kgm2", 0.00053}.
  std::vector<std::pair<std::string, double>> values;
  // Full keys and string values: {"drive_model.structure", "h-bridge-slow-decay"}.
  std::vector<std::pair<std::string, std::string>> strings;
  // Full keys and whole numbers, written as TOML integers: {"sensors.encoder_cpr", 128}.
  std::vector<std::pair<std::string, std::int64_t>> integers;
  // The provenance table this fit owns, replaced whole: "drop_weight" is
  // [provenance.drop_weight].
  std::string provenance_name;
  std::vector<std::pair<std::string, std::variant<double, std::int64_t, std::string>>> provenance;
};

// Why the file at `path` whose contents are `existing` must not be updated
// by --write-params (not a boram parameter file, or one without a
// [provenance] table: a hand-written file); nullopt when it may (blank, or a
// file of identified values). The one rule, used by the update below and by
// the output check before a command reads anything (formats/output_guard.hpp).
std::optional<std::string> identified_params_refusal(const std::string& existing,
                                                     const std::string& path);

// The new text of the file at `path` whose current contents are `existing`
// (nullopt or blank: a new file). Throws boram::Error naming `path` when the
// existing file is not a boram parameter file, or has no [provenance] table
// (then it is a hand-written file, and it is not rewritten).
std::string updated_identified_params(const std::optional<std::string>& existing,
                                      const std::string& path, const IdentifiedUpdate& update);

// Reads `path` if it exists, updates it, writes it whole or not at all.
void write_identified_params(const std::string& path, const IdentifiedUpdate& update);

}  // namespace boram
