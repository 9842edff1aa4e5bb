// The parameter file reader (src/formats/params.hpp) on arbitrary text. Either it
// throws boram::Error naming the file and line (or the missing `format`), or
// every value it returns passed the sign rules of docs/formats.md.
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>

#include "check.hpp"
#include "core/error.hpp"
#include "formats/params.hpp"

namespace {

using boram::fuzz::check;

constexpr std::array<std::string_view, 1> kFileLevel = {"missing required key 'format'"};

bool ends_with(std::string_view s, std::string_view tail) {
  return s.size() >= tail.size() && s.substr(s.size() - tail.size()) == tail;
}

// The format's sign rules, by the key's quantity: masses, inertias, lengths,
// radii, resistances, torque constants, supply voltages and gravity are
// positive; frictions, standard deviations, the drive's voltage drops,
// inductance, dead bands and the wheel's own share of J (zero puts all of J on
// the drive) are not negative (zero is a physical value).
bool may_be_zero(const std::string& key) {
  return ends_with(key, "_stddev") || key.find("friction") != std::string::npos ||
         ends_with(key, "_drop_V") || ends_with(key, "inductance_H") ||
         key.find("dead_band_duty") != std::string::npos || key == "wheel.inertia_kgm2";
}

void check_value(const boram::ParamEntry& e) {
  const std::string where = e.key + " (" + e.file + ":" + std::to_string(e.line) + ")";
  if (const double* v = std::get_if<double>(&e.value)) {
    check(std::isfinite(*v), "not finite: " + where);
    if (e.key.rfind("provenance.", 0) == 0 || e.key.rfind("simulation.", 0) == 0 ||
        e.key.rfind("kalman.", 0) == 0) {
      return;
    }
    if (ends_with(e.key, "_polarity")) {
      check(*v == 1 || *v == -1, "not a polarity: " + where);
    } else if (may_be_zero(e.key)) {
      check(*v >= 0, "negative: " + where);
    } else {
      check(*v > 0, "not positive: " + where);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::string name = "fuzz.toml";
  boram::ParamSet set;
  try {
    set = boram::ParamSet::parse(text, name);
  } catch (const boram::Error& e) {
    boram::fuzz::check_error_names_file(e.what(), name, boram::fuzz::line_count(text), kFileLevel);
    return 0;
  }
  const long lines = boram::fuzz::line_count(text);
  check(set.files() == name, "files");
  const boram::ParamEntry* format = set.find("format");
  check(format != nullptr && std::get<std::string>(format->value) == boram::kParamsFormat,
        "format");
  std::string previous;
  for (const boram::ParamEntry& e : set.entries()) {
    check(e.file == name, "entry file");
    check(e.line >= 1 && e.line <= lines, "entry line outside the file: " + e.key);
    check(previous.empty() || previous < e.key, "entries not sorted, or a key twice: " + e.key);
    previous = e.key;
    check_value(e);
  }
  for (const std::string& w : set.warnings()) {
    boram::fuzz::check_error_names_file(w, name, lines, std::array<std::string_view, 0>{});
  }
  // Layering a file over itself changes nothing.
  boram::ParamSet twice = set;
  twice.merge(set);
  check(twice.entries().size() == set.entries().size(), "merge with itself");
  // The robot either is complete and valid, or a key is named missing.
  try {
    const boram::RobotParams r = boram::robot_params(set);
    check(r.body_mass_kg > 0 && r.body_inertia_kgm2 > 0 && r.body_cg_distance_m > 0 &&
              r.wheel_mass_kg > 0 && r.wheel_radius_m > 0 && r.torque_constant_Nm_per_A > 0 &&
              r.resistance_ohm > 0 && r.motor_inertia_kgm2 > 0 && r.friction_torque_Nm >= 0 &&
              r.supply_V > 0 && r.pwm_hz > 0 && r.gravity_m_s2 > 0,
          "robot_params returned an invalid robot");
  } catch (const boram::Error& e) {
    const std::string m = e.what();
    check(m.rfind(name + ": missing required key '", 0) == 0, "robot_params: " + m);
  }
  return 0;
}
