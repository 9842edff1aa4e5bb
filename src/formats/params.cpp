#include "formats/params.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/constants.hpp"
#include "core/error.hpp"
#include "core/plausible.hpp"
#include "formats/atomic_file.hpp"
#include "formats/toml_fields.hpp"

namespace boram {
namespace {

enum class Rule {
  kPositive,     // a number > 0 (masses, inertias, lengths, R, K, voltages, g)
  kNonNegative,  // a number >= 0 (friction, standard deviations)
  kNumber,       // any finite number
  kSign,         // 1 or -1 (a motor's polarity)
  kFraction,     // a number in (0, 1] (an efficiency)
  kString,
  kBool,
  kNumberArray,  // an array of finite numbers
};

struct KeySpec {
  std::string_view key;  // a full key, or "table.*" for any key below it
  Rule rule;
  std::string_view what;  // for messages: "a mass", "a resistance"
};

// Every key the project knows. A key not matched here warns (a typo must not
// pass silently). Modules that add keys add them here, with their unit in the
// key's name.
constexpr KeySpec kKnownKeys[] = {
    {"format", Rule::kString, "the format version"},
    {"body.mass_kg", Rule::kPositive, "a mass"},
    {"body.inertia_kgm2", Rule::kPositive, "an inertia"},
    {"body.cg_distance_m", Rule::kPositive, "a length"},
    {"wheel.mass_kg", Rule::kPositive, "a mass"},
    {"wheel.radius_m", Rule::kPositive, "a radius"},
    // Optional: the wheel's own inertia J_w about its axle, the part of the
    // drop-weight's J that turns with the wheel (default: a uniform disc,
    // m r^2 / 2); the rest of J turns with the drive, relative to the body.
    {"wheel.inertia_kgm2", Rule::kNonNegative, "an inertia"},
    {"motor.torque_constant_Nm_per_A", Rule::kPositive, "a torque constant"},
    {"motor.resistance_ohm", Rule::kPositive, "a resistance"},
    {"motor.inertia_kgm2", Rule::kPositive, "an inertia"},
    {"motor.friction_torque_Nm", Rule::kNonNegative, "a friction torque"},
    // Optional: viscous friction b (torque -b w), written by `fit drop-weight`
    // (0 when the evidence chose Coulomb friction alone).
    {"motor.viscous_friction_Nm_s_per_rad", Rule::kNonNegative, "a viscous friction"},
    {"drive.supply_V", Rule::kPositive, "a supply voltage"},
    {"drive.pwm_hz", Rule::kPositive, "a PWM frequency"},
    {"drive.driver", Rule::kString, "the H-bridge chip (\"l293d\" or \"tb6612\")"},
    {"drive.driver_on_resistance_ohm", Rule::kNonNegative, "an on-resistance"},
    // The robot's encoders: counts per wheel revolution (a whole number;
    // read by `boram capture` for the log, compared with a log's encoder_cpr
    // by the fits).
    {"sensors.encoder_cpr", Rule::kPositive, "counts per revolution"},
    // The IMU's data-sheet constants and each motor's wiring, for the
    // balancing firmware's header (`boram gains`).
    {"sensors.accel_sensitivity_V_per_g", Rule::kPositive, "a sensitivity"},
    {"sensors.accel_zero_V", Rule::kPositive, "a zero-g voltage"},
    {"sensors.gyro_sensitivity_V_per_deg_s", Rule::kPositive, "a sensitivity"},
    {"sensors.gyro_null_V", Rule::kPositive, "a null voltage"},
    {"sensors.motor_left_polarity", Rule::kSign, "a motor's polarity"},
    {"sensors.motor_right_polarity", Rule::kSign, "a motor's polarity"},
    {"environment.gravity_m_s2", Rule::kPositive, "gravity"},
    // Uncertainties of identified values (written by the fits).
    {"motor.torque_constant_Nm_per_A_stddev", Rule::kNonNegative, "a standard deviation"},
    {"motor.resistance_ohm_stddev", Rule::kNonNegative, "a standard deviation"},
    {"motor.inertia_kgm2_stddev", Rule::kNonNegative, "a standard deviation"},
    {"motor.friction_torque_Nm_stddev", Rule::kNonNegative, "a standard deviation"},
    {"motor.viscous_friction_Nm_s_per_rad_stddev", Rule::kNonNegative, "a standard deviation"},
    // Tolerances of hand-measured values (`boram simulate --robustness`).
    {"body.mass_kg_stddev", Rule::kNonNegative, "a standard deviation"},
    {"body.inertia_kgm2_stddev", Rule::kNonNegative, "a standard deviation"},
    {"body.cg_distance_m_stddev", Rule::kNonNegative, "a standard deviation"},
    {"wheel.mass_kg_stddev", Rule::kNonNegative, "a standard deviation"},
    {"wheel.radius_m_stddev", Rule::kNonNegative, "a standard deviation"},
    {"drive.supply_V_stddev", Rule::kNonNegative, "a standard deviation"},
    // The lowest supply the robot runs on, the bottom of the range the
    // balancing firmware's drive inverse is built for (controller_supply_V).
    {"drive.supply_min_V", Rule::kPositive, "a supply voltage"},
    // The drive between the duty and the motor, identified with it by `boram
    // fit motor` (src/core/drive_model.hpp, docs/drive-model.md). Without the
    // table the drive is the paper's: v = duty * supply_V.
    {"drive_model.structure", Rule::kString,
     "a drive structure (\"ideal\", \"resistive-drop\", \"h-bridge-slow-decay\", "
     "\"h-bridge-fast-decay\" or \"mosfet-short-brake\")"},
    {"drive_model.driver_on_resistance_ohm", Rule::kNonNegative, "an on-resistance"},
    {"drive_model.driver_drop_V", Rule::kNonNegative, "a voltage drop"},
    {"drive_model.diode_drop_V", Rule::kNonNegative, "a voltage drop"},
    {"drive_model.inductance_H", Rule::kNonNegative, "an inductance"},
    {"drive_model.driver_drop_asymmetry_V", Rule::kNumber, "a difference of voltage drops"},
    {"drive_model.brake_drop_V", Rule::kNonNegative, "a voltage drop"},
    {"drive_model.brake_drop_V_stddev", Rule::kNonNegative, "a standard deviation"},
    {"drive_model.driver_drop_asymmetry_V_stddev", Rule::kNonNegative, "a standard deviation"},
    {"drive_model.driver_drop_V_stddev", Rule::kNonNegative, "a standard deviation"},
    {"drive_model.diode_drop_V_stddev", Rule::kNonNegative, "a standard deviation"},
    {"drive_model.inductance_H_stddev", Rule::kNonNegative, "a standard deviation"},
    {"drive_model.dead_band_duty_forward", Rule::kNonNegative, "a duty"},
    {"drive_model.dead_band_duty_backward", Rule::kNonNegative, "a duty"},
    {"drive_model.torque_per_volt_Nm_per_V", Rule::kPositive, "a torque per volt"},
    {"drive_model.torque_per_volt_Nm_per_V_stddev", Rule::kNonNegative, "a standard deviation"},
    {"drive_model.torque_per_volt_backward_Nm_per_V", Rule::kPositive, "a torque per volt"},
    {"drive_model.torque_per_volt_backward_Nm_per_V_stddev", Rule::kNonNegative,
     "a standard deviation"},
    {"drive_model.damping_Nm_s_per_rad", Rule::kPositive, "a damping"},
    {"drive_model.damping_Nm_s_per_rad_stddev", Rule::kNonNegative, "a standard deviation"},
    // K measured directly (`boram fit back-emf --write-params`), a prior for
    // the motor and drive fit.
    {"motor.measured_torque_constant_Nm_per_A", Rule::kPositive, "a torque constant"},
    {"motor.measured_torque_constant_Nm_per_A_stddev", Rule::kNonNegative, "a standard deviation"},
    // The gear's efficiency and the values corrected for it (`boram fit gear`,
    // docs/drop-weight.md "Lifting the weight: the gear's efficiency").
    {"motor.gear_efficiency", Rule::kFraction, "an efficiency"},
    {"motor.gear_efficiency_stddev", Rule::kNonNegative, "a standard deviation"},
    // The smallest efficiency fit motor's intervals take when none is measured.
    {"motor.gear_efficiency_min", Rule::kFraction, "an efficiency"},
    {"gear.inertia_kgm2", Rule::kPositive, "an inertia"},
    {"gear.rotor_inertia_kgm2", Rule::kPositive, "an inertia"},
    {"gear.friction_torque_Nm", Rule::kNonNegative, "a friction torque"},
    {"gear.resistance_ohm", Rule::kPositive, "a resistance"},
    {"gear.damping_Nm_s_per_rad", Rule::kPositive, "a damping"},
    {"gear.torque_per_volt_Nm_per_V", Rule::kPositive, "a torque per volt"},
    {"gear.forward_inertia_kgm2", Rule::kPositive, "an inertia"},
    {"gear.forward_friction_torque_Nm", Rule::kNonNegative, "a friction torque"},
    {"gear.forward_damping_Nm_s_per_rad", Rule::kPositive, "a damping"},
    {"gear.forward_torque_per_volt_Nm_per_V", Rule::kPositive, "a torque per volt"},
    {"gear.inertia_kgm2_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.rotor_inertia_kgm2_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.friction_torque_Nm_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.resistance_ohm_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.damping_Nm_s_per_rad_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.torque_per_volt_Nm_per_V_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.forward_inertia_kgm2_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.forward_friction_torque_Nm_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.forward_damping_Nm_s_per_rad_stddev", Rule::kNonNegative, "a standard deviation"},
    {"gear.forward_torque_per_volt_Nm_per_V_stddev", Rule::kNonNegative, "a standard deviation"},
    // Where identified values came from: free-form strings and numbers.
    {"provenance.*", Rule::kNumber, "provenance"},
    // The simulated robot (src/core/plant.hpp, docs/simulation.md): opt-in
    // hardware effects; without them the motor sees exactly duty * supply_V.
    {"simulation.step_s", Rule::kPositive, "an integration step"},
    {"simulation.motor_left_polarity", Rule::kSign, "a motor's polarity"},
    {"simulation.motor_right_polarity", Rule::kSign, "a motor's polarity"},
    {"simulation.pwm_switching", Rule::kBool, "whether to simulate each PWM period"},
    {"simulation.pwm_decay", Rule::kString, "the PWM decay mode (\"fast\" or \"slow\")"},
    {"simulation.driver", Rule::kString, "the H-bridge chip (\"l293d\" or \"tb6612\")"},
    {"simulation.brake", Rule::kString, "the L293D's brake (\"short\" or \"sink-diode\")"},
    {"simulation.driver_on_resistance_ohm", Rule::kNonNegative, "an on-resistance"},
    {"simulation.inductance_H", Rule::kNonNegative, "an inductance"},
    {"simulation.driver_drop_V", Rule::kNonNegative, "a voltage drop"},
    {"simulation.diode_drop_V", Rule::kNonNegative, "a voltage drop"},
    {"simulation.driver_drop_asymmetry_V", Rule::kNumber, "a difference of voltage drops"},
    {"simulation.battery_resistance_ohm", Rule::kNonNegative, "a resistance"},
    {"simulation.driver_drop_ohm", Rule::kNonNegative, "a resistance"},
    {"simulation.viscous_friction_Nm_s_per_rad", Rule::kNonNegative, "a viscous friction"},
    {"simulation.breakaway_friction_ratio", Rule::kPositive, "a friction ratio"},
    {"simulation.stribeck_speed_rad_s", Rule::kPositive, "a speed"},
    {"simulation.gear_efficiency", Rule::kPositive, "an efficiency"},
    {"simulation.voltage_limit_V", Rule::kPositive, "a voltage limit"},
    {"simulation.friction_smoothing_rad_s", Rule::kPositive, "a speed"},
    {"simulation.encoder_cpr", Rule::kPositive, "counts per revolution"},
    {"simulation.encoder_phase", Rule::kNonNegative, "a fraction of a count"},
    {"simulation.adc_reference_V", Rule::kPositive, "a reference voltage"},
    {"simulation.accel_sensitivity_V_per_g", Rule::kPositive, "a sensitivity"},
    {"simulation.accel_zero_V", Rule::kNonNegative, "a voltage"},
    {"simulation.accel_noise_V", Rule::kNonNegative, "a standard deviation"},
    {"simulation.gyro_sensitivity_V_per_deg_s", Rule::kPositive, "a sensitivity"},
    {"simulation.gyro_null_V", Rule::kNonNegative, "a voltage"},
    {"simulation.gyro_noise_V", Rule::kNonNegative, "a standard deviation"},
    {"simulation.gyro_bias_rad_s", Rule::kNumber, "a gyro bias"},
    {"simulation.gyro_bias_drift_rad_s_per_sqrt_s", Rule::kNonNegative, "a random-walk intensity"},
    {"simulation.imu_height_m", Rule::kPositive, "a length"},
    {"simulation.imu_tilt_rad", Rule::kNumber, "an angle"},
    {"simulation.mechanics", Rule::kString,
     "the balance mechanics (\"paper\" or \"drive-on-body\")"},
    {"simulation.accel_bandwidth_hz", Rule::kNonNegative, "a bandwidth"},
    {"simulation.sample_jitter_s", Rule::kNonNegative, "a standard deviation"},
    {"simulation.emf_bias_V", Rule::kNonNegative, "a voltage"},
    {"simulation.emf_filter_tau_s", Rule::kNonNegative, "a time constant"},
    {"simulation.emf_noise_V", Rule::kNonNegative, "a standard deviation"},
    {"simulation.backlash_rad", Rule::kNonNegative, "an angle"},
    {"simulation.backlash_damping_ratio", Rule::kNonNegative, "a damping ratio"},
    // The attitude filter (src/core/imu_kalman.hpp, docs/kalman.md): its
    // tuning, written by `boram kalman --write-params`, read by `boram gains`,
    // and what the still stretch measured.
    {"kalman.q_angle_rad2_per_s", Rule::kPositive, "a process noise density"},
    {"kalman.q_gyro_rad2_per_s3", Rule::kPositive, "a process noise density"},
    {"kalman.r_angle_rad2", Rule::kPositive, "a measurement variance"},
    {"kalman.gyro_bias_rad_s", Rule::kNumber, "a gyro bias"},
    {"kalman.gyro_noise_rad_s", Rule::kNonNegative, "a standard deviation"},
    {"kalman.accel_angle_noise_rad", Rule::kNonNegative, "a standard deviation"},
};

const KeySpec* find_common_spec(std::string_view key) {
  for (const KeySpec& spec : kKnownKeys) {
    if (spec.key == key) return &spec;
    if (spec.key.size() > 2 && spec.key.substr(spec.key.size() - 2) == ".*") {
      std::string_view prefix = spec.key.substr(0, spec.key.size() - 1);  // "table."
      if (key.substr(0, prefix.size()) == prefix) return &spec;
    }
  }
  return nullptr;
}

// One wheel's own values (docs/formats.md, "Per-wheel values"): a key of
// [drive_model.left], [drive_model.right], [simulation.left] or
// [simulation.right] has the rule and range of the same name in the common
// table, or in [motor] for the wheel's K and R. Returns the common key, or
// the key itself when it is not a per-wheel key.
// The structure and everything else stay common (both wheels share the
// driver chip and the simulated sensors).
constexpr std::string_view kPerWheelKeys[] = {"torque_constant_Nm_per_A",
                                              "torque_constant_Nm_per_A_stddev",
                                              "resistance_ohm",
                                              "resistance_ohm_stddev",
                                              "driver_drop_V",
                                              "driver_drop_V_stddev",
                                              "diode_drop_V",
                                              "diode_drop_V_stddev",
                                              "inductance_H",
                                              "inductance_H_stddev",
                                              "driver_drop_asymmetry_V",
                                              "driver_drop_asymmetry_V_stddev",
                                              "brake_drop_V",
                                              "brake_drop_V_stddev",
                                              "dead_band_duty_forward",
                                              "dead_band_duty_backward",
                                              "torque_per_volt_Nm_per_V",
                                              "torque_per_volt_Nm_per_V_stddev",
                                              "torque_per_volt_backward_Nm_per_V",
                                              "torque_per_volt_backward_Nm_per_V_stddev",
                                              "damping_Nm_s_per_rad",
                                              "damping_Nm_s_per_rad_stddev"};
constexpr std::string_view kSimulatedPerWheelKeys[] = {"torque_constant_Nm_per_A", "resistance_ohm",
                                                       "driver_drop_V", "diode_drop_V",
                                                       "driver_drop_asymmetry_V"};

std::string common_key(std::string_view key) {
  for (std::string_view table : {"drive_model.", "simulation."}) {
    for (std::string_view wheel : {"left.", "right."}) {
      const std::string prefix = std::string(table) + std::string(wheel);
      if (key.substr(0, prefix.size()) != prefix) continue;
      const std::string_view rest = key.substr(prefix.size());
      bool allowed = false;
      if (table == "drive_model.") {
        for (std::string_view k : kPerWheelKeys) allowed = allowed || k == rest;
      } else {
        for (std::string_view k : kSimulatedPerWheelKeys) allowed = allowed || k == rest;
      }
      if (!allowed) return std::string(key);  // unknown: warned
      const std::string in_table = std::string(table) + std::string(rest);
      if (find_common_spec(in_table) != nullptr) return in_table;
      return "motor." + std::string(rest);
    }
  }
  return std::string(key);
}

const KeySpec* find_spec(std::string_view key) { return find_common_spec(common_key(key)); }

std::string type_name(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a number";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::table:
      return "a table";
    default:
      return "a date or time";
  }
}

[[noreturn]] void reject(const std::string& file, const toml::node& node, std::string_view key,
                         std::string_view why) {
  throw Error(fmt::format("{}:{}: key '{}' = {}: {}", file, node.source().begin.line, key,
                          toml_value_text(node), why));
}

double checked_number(const std::string& file, const toml::node& node, std::string_view key,
                      const KeySpec& spec) {
  std::optional<double> value;
  if (auto i = node.as_integer()) value = static_cast<double>(i->get());
  if (auto f = node.as_floating_point()) value = f->get();
  if (!value) reject(file, node, key, fmt::format("must be a number, not {}", type_name(node)));
  if (!std::isfinite(*value)) reject(file, node, key, "must be finite");
  if (spec.rule == Rule::kPositive && !(*value > 0)) {
    reject(file, node, key, fmt::format("must be positive ({})", spec.what));
  }
  if (spec.rule == Rule::kNonNegative && *value < 0) {
    reject(file, node, key, fmt::format("must not be negative ({})", spec.what));
  }
  if (spec.rule == Rule::kFraction && !(*value > 0 && *value <= 1)) {
    reject(file, node, key, fmt::format("must be in (0, 1] ({})", spec.what));
  }
  if (spec.rule == Rule::kSign && *value != 1 && *value != -1) {
    reject(file, node, key, fmt::format("must be 1 or -1 ({})", spec.what));
  }
  if (auto why = implausible(common_key(key), *value)) reject(file, node, key, *why);
  return *value;
}

// Every key a file may hold, spelt out (for the nearest to an unknown one).
std::vector<std::string> known_key_names() {
  std::vector<std::string> out;
  for (const KeySpec& spec : kKnownKeys) {
    if (spec.key.size() > 2 && spec.key.substr(spec.key.size() - 2) == ".*") continue;
    out.emplace_back(spec.key);
  }
  for (std::string_view wheel : {"left.", "right."}) {
    for (std::string_view k : kPerWheelKeys) {
      out.push_back("drive_model." + std::string(wheel) + std::string(k));
    }
    for (std::string_view k : kSimulatedPerWheelKeys) {
      out.push_back("simulation." + std::string(wheel) + std::string(k));
    }
  }
  return out;
}

// `unknown`: {line, key} of each key no spec matches.
void flatten(const toml::table& table, const std::string& prefix, const std::string& file,
             std::vector<ParamEntry>& out, std::vector<std::pair<int, std::string>>& unknown) {
  for (auto&& [name, node] : table) {
    std::string key =
        prefix.empty() ? std::string(name.str()) : prefix + "." + std::string(name.str());
    if (auto sub = node.as_table()) {
      flatten(*sub, key, file, out, unknown);
      continue;
    }
    ParamEntry entry;
    entry.key = key;
    entry.file = file;
    entry.line = static_cast<int>(node.source().begin.line);
    const KeySpec* spec = find_spec(key);
    if (spec == nullptr) {
      unknown.emplace_back(entry.line, key);
      continue;
    }
    switch (spec->rule) {
      case Rule::kString:
        if (!node.is_string()) {
          reject(file, node, key, fmt::format("must be a string, not {}", type_name(node)));
        }
        entry.value = std::string(node.as_string()->get());
        break;
      case Rule::kBool:
        if (!node.is_boolean()) {
          reject(file, node, key, fmt::format("must be true or false, not {}", type_name(node)));
        }
        entry.value = node.as_boolean()->get();
        break;
      case Rule::kNumberArray: {
        auto array = node.as_array();
        if (array == nullptr) {
          reject(file, node, key,
                 fmt::format("must be an array of numbers, not {}", type_name(node)));
        }
        std::vector<double> values;
        for (auto&& item : *array) values.push_back(checked_number(file, item, key, *spec));
        entry.value = std::move(values);
        break;
      }
      default:
        if (spec->key == "provenance.*" && node.is_string()) {
          entry.value = std::string(node.as_string()->get());
        } else {
          entry.value = checked_number(file, node, key, *spec);
        }
    }
    out.push_back(std::move(entry));
  }
}

bool by_key(const ParamEntry& a, const ParamEntry& b) { return a.key < b.key; }

}  // namespace

ParamSet ParamSet::parse(std::string_view text, const std::string& name) {
  toml::table table;
  try {
    table = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}: not a valid TOML file: {}", name, e.source().begin.line,
                            e.description()));
  }
  ParamSet set;
  set.files_.push_back(name);
  std::vector<std::pair<int, std::string>> unknown;
  flatten(table, "", name, set.entries_, unknown);
  std::sort(set.entries_.begin(), set.entries_.end(), by_key);
  const ParamEntry* format = set.find("format");
  if (format == nullptr) {
    throw Error(
        fmt::format("{}: missing required key 'format' (expected \"{}\")", name, kParamsFormat));
  }
  if (std::get<std::string>(format->value) != kParamsFormat) {
    throw Error(fmt::format("{}:{}: key 'format' = \"{}\": unknown format (expected \"{}\")", name,
                            format->line, std::get<std::string>(format->value), kParamsFormat));
  }
  // After the format: a file of another kind is named as such first.
  set.warnings_ = unknown_key_warnings(name, std::move(unknown), known_key_names());
  return set;
}

ParamSet ParamSet::load(const std::vector<std::string>& paths) {
  if (paths.empty()) throw Error("no parameter file given");
  ParamSet merged;
  for (const std::string& path : paths) {
    std::string contents;
    try {
      contents = read_file(path);
    } catch (const Error&) {
      throw Error(fmt::format("{}: cannot open parameter file", path));
    }
    if (contents.find('\0') != std::string::npos) {
      throw Error(fmt::format("{}: not a text file (contains a NUL byte)", path));
    }
    ParamSet one = parse(contents, path);
    if (merged.files_.empty()) {
      merged = std::move(one);
    } else {
      merged.merge(one);
    }
  }
  return merged;
}

void ParamSet::merge(const ParamSet& later) {
  for (const ParamEntry& entry : later.entries_) {
    auto it = std::lower_bound(entries_.begin(), entries_.end(), entry, by_key);
    if (it != entries_.end() && it->key == entry.key) {
      *it = entry;
    } else {
      entries_.insert(it, entry);
    }
  }
  files_.insert(files_.end(), later.files_.begin(), later.files_.end());
  warnings_.insert(warnings_.end(), later.warnings_.begin(), later.warnings_.end());
}

const ParamEntry* ParamSet::find(std::string_view key) const {
  auto it = std::lower_bound(entries_.begin(), entries_.end(), key,
                             [](const ParamEntry& e, std::string_view k) { return e.key < k; });
  if (it != entries_.end() && it->key == key) return &*it;
  return nullptr;
}

bool ParamSet::has(std::string_view key) const { return find(key) != nullptr; }

std::string ParamSet::files() const {
  std::string out;
  for (const std::string& f : files_) {
    if (!out.empty()) out += ", ";
    out += f;
  }
  return out;
}

std::string ParamSet::where(std::string_view key) const {
  if (const ParamEntry* e = find(key)) return fmt::format("{}:{}", e->file, e->line);
  return files();
}

std::optional<double> ParamSet::optional_number(std::string_view key) const {
  const ParamEntry* e = find(key);
  if (e == nullptr) return std::nullopt;
  if (const double* d = std::get_if<double>(&e->value)) return *d;
  throw Error(fmt::format("{}:{}: key '{}' must be a number", e->file, e->line, key));
}

std::optional<std::string> ParamSet::optional_string(std::string_view key) const {
  const ParamEntry* e = find(key);
  if (e == nullptr) return std::nullopt;
  if (const std::string* s = std::get_if<std::string>(&e->value)) return *s;
  throw Error(fmt::format("{}:{}: key '{}' must be a string", e->file, e->line, key));
}

std::optional<bool> ParamSet::optional_bool(std::string_view key) const {
  const ParamEntry* e = find(key);
  if (e == nullptr) return std::nullopt;
  if (const bool* b = std::get_if<bool>(&e->value)) return *b;
  throw Error(fmt::format("{}:{}: key '{}' must be true or false", e->file, e->line, key));
}

double ParamSet::number(std::string_view key) const {
  if (auto v = optional_number(key)) return *v;
  throw Error(fmt::format("{}: missing required key '{}'", files(), key));
}

double gravity_m_s2(const ParamSet& params) {
  return params.optional_number("environment.gravity_m_s2").value_or(kStandardGravity_m_s2);
}

double supply_min_V(const ParamSet& p) {
  const double nominal = p.number("drive.supply_V");
  const auto min = p.optional_number("drive.supply_min_V");
  if (min && *min > nominal) {
    throw Error(fmt::format("{}: drive.supply_min_V = {} V is above drive.supply_V = {} V ({})",
                            p.where("drive.supply_min_V"), *min, nominal,
                            p.where("drive.supply_V")));
  }
  return min.value_or(kDefaultSupplyMinFraction * nominal);
}

double controller_supply_V(const ParamSet& p) {
  RobotParams supply;
  supply.supply_V = p.number("drive.supply_V");
  supply.supply_min_V = supply_min_V(p);
  return assumed_supply_V(supply);
}

RobotParams robot_params(const ParamSet& p) {
  RobotParams r;
  r.body_mass_kg = p.number("body.mass_kg");
  r.body_inertia_kgm2 = p.number("body.inertia_kgm2");
  r.body_cg_distance_m = p.number("body.cg_distance_m");
  r.wheel_mass_kg = p.number("wheel.mass_kg");
  r.wheel_radius_m = p.number("wheel.radius_m");
  r.torque_constant_Nm_per_A = p.number("motor.torque_constant_Nm_per_A");
  r.resistance_ohm = p.number("motor.resistance_ohm");
  r.motor_inertia_kgm2 = p.number("motor.inertia_kgm2");
  r.friction_torque_Nm = p.number("motor.friction_torque_Nm");
  r.supply_V = p.number("drive.supply_V");
  r.supply_min_V = supply_min_V(p);
  r.pwm_hz = p.number("drive.pwm_hz");
  r.gravity_m_s2 = gravity_m_s2(p);
  if (auto m = p.optional_string("simulation.mechanics")) {
    try {
      r.mechanics = balance_mechanics_of(*m);
    } catch (const Error& e) {
      const ParamEntry* entry = p.find("simulation.mechanics");
      throw e.within(fmt::format("{}:{}: simulation.mechanics", entry->file, entry->line));
    }
  }
  if (auto jw = p.optional_number("wheel.inertia_kgm2")) {
    r.wheel_inertia_kgm2 = *jw;
    try {
      inertia_split(r);
    } catch (const Error& e) {
      const ParamEntry* entry = p.find("wheel.inertia_kgm2");
      throw e.within(fmt::format("{}:{}: wheel.inertia_kgm2", entry->file, entry->line));
    }
  }
  return r;
}

}  // namespace boram
