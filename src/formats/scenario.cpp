#include "formats/scenario.hpp"

#include <fmt/format.h>

#include <cmath>

#include "core/error.hpp"
#include "formats/toml_fields.hpp"

namespace boram {
namespace {

ScenarioFile from_fields(const TomlFields& f) {
  ScenarioFile out;
  Scenario& s = out.scenario;
  const std::string format = f.required_string("format");
  if (format != kScenarioFormat) {
    f.reject("format", fmt::format("unknown format (expected \"{}\")", kScenarioFormat));
  }
  auto set = [&f](const char* key, double& value, Sign sign) {
    if (auto v = f.number(key, sign)) value = *v;
  };
  set("duration_s", s.duration_s, Sign::kPositive);
  if (s.duration_s > 3600) f.reject("duration_s", "must be at most 3600 s");
  set("initial_theta_rad", s.initial_theta_rad, Sign::kAny);
  if (std::abs(s.initial_theta_rad) >= 1.5)
    f.reject("initial_theta_rad", "must be within +-1.5 rad");
  set("x_step_m", s.x_step_m, Sign::kAny);
  set("x_step_time_s", s.x_step_time_s, Sign::kNonNegative);
  set("impulse_rad_s", s.impulse_rad_s, Sign::kAny);
  set("impulse_width_s", s.impulse_width_s, Sign::kNonNegative);
  set("impulse_period_s", s.impulse_period_s, Sign::kPositive);
  if (s.impulse_width_s > s.impulse_period_s) {
    f.reject("impulse_width_s", "must not exceed impulse_period_s");
  }
  set("impulse_start_s", s.impulse_start_s, Sign::kNonNegative);
  set("theta_step_rad", s.theta_step_rad, Sign::kAny);
  set("theta_step_time_s", s.theta_step_time_s, Sign::kNonNegative);
  set("theta_step_duration_s", s.theta_step_duration_s, Sign::kNonNegative);
  if (s.theta_step_duration_s > 1) f.reject("theta_step_duration_s", "must be at most 1 s");
  if (auto kind = f.string("theta_step_kind")) {
    if (*kind == "cg") {
      s.theta_step_kind = ThetaStepKind::kCg;
    } else if (*kind == "tilt") {
      s.theta_step_kind = ThetaStepKind::kTilt;
    } else {
      f.reject("theta_step_kind", "must be \"cg\" or \"tilt\"");
    }
  }
  out.warnings = f.unknown_keys({"format", "duration_s", "initial_theta_rad", "x_step_m",
                                 "x_step_time_s", "impulse_rad_s", "impulse_width_s",
                                 "impulse_period_s", "impulse_start_s", "theta_step_rad",
                                 "theta_step_time_s", "theta_step_kind", "theta_step_duration_s"});
  return out;
}

}  // namespace

ScenarioFile parse_scenario(std::string_view text, const std::string& name) {
  return from_fields(TomlFields::parse(text, name));
}

ScenarioFile read_scenario(const std::string& path) { return from_fields(TomlFields::load(path)); }

}  // namespace boram
