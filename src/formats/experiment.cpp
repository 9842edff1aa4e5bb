#include "formats/experiment.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/servo_loop.hpp"
#include "formats/atomic_file.hpp"
#include "formats/log.hpp"
#include "formats/toml_fields.hpp"
#include "onboard/boram_protocol.h"

namespace boram {
namespace {

// Validation: duties[i] for segment_s[i], one straight after the other.
void read_validation(const TomlFields& f, ExperimentSpec& s) {
  auto duties = f.numbers("duties");
  if (!duties) throw Error(fmt::format("{}: missing required key 'duties'", f.name()));
  auto segments = f.numbers("segment_s");
  if (!segments) throw Error(fmt::format("{}: missing required key 'segment_s'", f.name()));
  if (duties->empty()) f.reject("duties", "must hold at least one duty");
  if (duties->size() > BP_MAX_SEGMENTS) {
    f.reject("duties", fmt::format("holds {} segments; the logging firmware takes at most {}",
                                   duties->size(), BP_MAX_SEGMENTS));
  }
  if (segments->size() != duties->size()) {
    f.reject("segment_s", fmt::format("holds {} durations for {} duties (one per duty)",
                                      segments->size(), duties->size()));
  }
  for (double d : *duties) {
    if (std::abs(d) > 1) f.reject("duties", "every duty must be in [-1, 1]");
  }
  double total = 0;
  for (std::size_t i = 0; i < segments->size(); ++i) {
    const double len = (*segments)[i];
    if (!(len > 0)) f.reject("segment_s", fmt::format("segment {} must be positive", i + 1));
    // The firmware counts a segment in 16 bits of samples.
    const double samples = len * s.sample_rate_hz;
    if (samples < 1) {
      f.reject("segment_s", fmt::format("segment {} ({} s) is shorter than one sample at {} Hz",
                                        i + 1, len, s.sample_rate_hz));
    }
    if (samples > BP_MAX_SEGMENT_TICKS + 0.5) {
      f.reject(
          "segment_s",
          fmt::format("segment {} ({} s) is {} samples at {} Hz; the logging firmware "
                      "holds at most {} per segment",
                      i + 1, len, std::lround(samples), s.sample_rate_hz, BP_MAX_SEGMENT_TICKS));
    }
    total += len;
  }
  if (s.duration_s < total - 1e-9) {
    f.reject("duration_s",
             fmt::format("is shorter than the {} segments ({} s)", segments->size(), total));
  }
  s.duties = *duties;
  s.segment_s = *segments;
}

Experiment from_fields(const TomlFields& f) {
  Experiment e;
  e.path = f.name();
  ExperimentSpec& s = e.spec;
  const std::string format = f.required_string("format");
  if (format != kExperimentFormat) {
    f.reject("format", fmt::format("unknown format (expected \"{}\")", kExperimentFormat));
  }
  s.experiment = f.required_string("experiment");
  if (std::find(kLogExperiments.begin(), kLogExperiments.end(), s.experiment) ==
      kLogExperiments.end()) {
    f.reject("experiment", fmt::format("must be one of {}", fmt::join(kLogExperiments, ", ")));
  }
  s.sample_rate_hz = f.required_number("sample_rate_hz", Sign::kPositive);
  if (s.sample_rate_hz > 20000) f.reject("sample_rate_hz", "must be at most 20000 Hz");
  s.duration_s =
      f.required_plausible_number("duration_s", "experiment.duration_s", Sign::kPositive);
  if (auto v = f.number("pwm_hz", Sign::kPositive)) {
    if (*v != 31370 && *v != 3921) {
      f.reject("pwm_hz", "must be 31370 or 3921 (Timer0 phase-correct, prescaler 1 or 8)");
    }
    s.pwm_hz = *v;
  }
  if (auto v = f.plausible_number("supply_V", "drive.supply_V", Sign::kPositive)) {
    e.supply_V = *v;
    e.supply_V_where = f.where("supply_V");
  }
  if (auto v = f.plausible_number("encoder_cpr", "sensors.encoder_cpr", Sign::kPositive)) {
    e.encoder_cpr = static_cast<int>(*v);
    e.encoder_cpr_where = f.where("encoder_cpr");
  }
  std::vector<std::string_view> known = {"format", "experiment", "sample_rate_hz", "duration_s",
                                         "pwm_hz", "supply_V",   "encoder_cpr"};
  // Keys that apply to some experiments only: a warning elsewhere.
  auto only_for = [&](std::initializer_list<std::string_view> kinds,
                      std::initializer_list<std::string_view> keys) {
    const bool applies = std::find(kinds.begin(), kinds.end(), s.experiment) != kinds.end();
    std::string names;
    for (std::string_view k : kinds) names += (names.empty() ? "" : " and ") + std::string(k);
    for (std::string_view k : keys) {
      known.push_back(k);
      if (!applies && f.has(k)) {
        e.warnings.push_back(
            fmt::format("{}: key '{}' applies to {} runs only; ignored", f.name(), k, names));
      }
    }
  };
  only_for({"torque-speed", "validation"}, {"duties"});
  only_for({"torque-speed"}, {"step_s", "rest_s"});
  only_for({"validation"}, {"segment_s"});
  only_for({"drop-weight", "torque-speed"}, {"load_mass_kg", "pulley_radius_m", "wheel"});
  only_for({"drop-weight"}, {"drop_m", "release_s", "emf_divider_gain", "emf_wheel"});
  only_for({"imu"}, {"still_s", "tilt_amplitude_rad", "tilt_period_s", "tilt_fast_period_s"});
  only_for({"swing"}, {"added_mass_kg", "added_mass_distance_m", "deflection_rad", "hold_s"});
  only_for({"servo"}, {"controller", "step_rad"});

  if (s.experiment == "torque-speed") {
    auto duties = f.numbers("duties");
    if (!duties) throw Error(fmt::format("{}: missing required key 'duties'", f.name()));
    if (duties->empty()) f.reject("duties", "must hold at least one duty");
    for (double d : *duties) {
      if (d == 0 || std::abs(d) > 1) f.reject("duties", "every duty must be non-zero, in [-1, 1]");
    }
    s.duties = *duties;
    s.step_s = f.required_number("step_s", Sign::kPositive);
    s.rest_s = f.required_number("rest_s", Sign::kNonNegative);
    const double needed = static_cast<double>(s.duties.size()) * (s.step_s + s.rest_s) - s.rest_s;
    if (s.duration_s < needed - 1e-9) {
      f.reject("duration_s",
               fmt::format("is shorter than the {} steps need ({} s)", s.duties.size(), needed));
    }
    // A lift (experiments/lift.toml): a weight on the rim that positive duty
    // winds up. Both keys or neither.
    const bool has_mass = f.has("load_mass_kg"), has_radius = f.has("pulley_radius_m");
    if (has_mass != has_radius) {
      f.reject(has_mass ? "load_mass_kg" : "pulley_radius_m",
               "a lift needs load_mass_kg and pulley_radius_m together");
    }
    if (has_mass) {
      s.load_mass_kg = f.required_plausible_number("load_mass_kg", "load.mass_kg", Sign::kPositive);
      s.pulley_radius_m =
          f.required_plausible_number("pulley_radius_m", "load.pulley_radius_m", Sign::kPositive);
      for (double d : s.duties) {
        if (d < 0) f.reject("duties", "a lift's duties must be positive (positive duty lifts)");
      }
    }
    if (auto w = f.string("wheel")) {
      if (!has_mass) f.reject("wheel", "applies to a lift only (with load_mass_kg)");
      if (*w != "left" && *w != "right") f.reject("wheel", "must be \"left\" or \"right\"");
      s.drop_wheel = *w == "left" ? 0 : 1;
    }
  }
  if (s.experiment == "validation") read_validation(f, s);
  if (s.experiment == "drop-weight") {
    s.load_mass_kg = f.required_plausible_number("load_mass_kg", "load.mass_kg", Sign::kPositive);
    s.pulley_radius_m =
        f.required_plausible_number("pulley_radius_m", "load.pulley_radius_m", Sign::kPositive);
    if (auto v = f.plausible_number("drop_m", "load.drop_m", Sign::kPositive)) s.drop_m = *v;
    if (auto v = f.number("release_s", Sign::kNonNegative)) s.release_s = *v;
    if (s.release_s >= s.duration_s) {
      // Name the key the file holds: without release_s, the default is too late.
      if (f.has("release_s")) f.reject("release_s", "must come before the end (duration_s)");
      f.reject("duration_s", fmt::format("must be longer than the release time (release_s, "
                                         "default {} s)",
                                         s.release_s));
    }
    if (auto w = f.string("wheel")) {
      if (*w != "left" && *w != "right") f.reject("wheel", "must be \"left\" or \"right\"");
      s.drop_wheel = *w == "left" ? 0 : 1;
    }
    // The back-emf channel (docs/drop-weight.md): the measured wheel's motor
    // leads across a divider into A5.
    if (auto g = f.number("emf_divider_gain", Sign::kPositive)) {
      if (*g >= 1) f.reject("emf_divider_gain", "must be below 1 (R2 / (R1 + R2))");
      s.emf_divider_gain = *g;
    }
    s.emf_wheel = s.drop_wheel;
    if (auto w = f.string("emf_wheel")) {
      if (*w != "left" && *w != "right") f.reject("emf_wheel", "must be \"left\" or \"right\"");
      if (s.emf_divider_gain == 0) {
        e.warnings.push_back(fmt::format(
            "{}: key 'emf_wheel' without 'emf_divider_gain' (no back-emf channel); ignored",
            f.where("emf_wheel")));
      }
      s.emf_wheel = *w == "left" ? 0 : 1;
    }
  }
  if (s.experiment == "imu") {
    if (auto v = f.number("still_s", Sign::kNonNegative)) s.still_s = *v;
    if (auto v = f.number("tilt_amplitude_rad", Sign::kNonNegative)) s.tilt_amplitude_rad = *v;
    if (s.tilt_amplitude_rad >= 1.2) f.reject("tilt_amplitude_rad", "must be below 1.2 rad");
    if (auto v = f.number("tilt_period_s", Sign::kPositive)) s.tilt_period_s = *v;
    if (auto v = f.number("tilt_fast_period_s", Sign::kPositive)) s.tilt_fast_period_s = *v;
  }
  if (s.experiment == "swing") {
    // Both or neither: a mass without its place (or a place without a mass)
    // would give a second run the fit cannot use.
    const bool has_mass = f.has("added_mass_kg"), has_distance = f.has("added_mass_distance_m");
    if (has_mass != has_distance) {
      f.reject(has_mass ? "added_mass_kg" : "added_mass_distance_m",
               "needs added_mass_distance_m and added_mass_kg together (0 and 0 for the plain "
               "body)");
    }
    if (auto v = f.number("added_mass_kg", Sign::kNonNegative)) s.added_mass_kg = *v;
    if (auto v = f.number("added_mass_distance_m", Sign::kNonNegative)) {
      s.added_mass_distance_m = *v;
    }
    if ((s.added_mass_kg > 0) != (s.added_mass_distance_m > 0)) {
      f.reject("added_mass_distance_m",
               "must be positive with a positive added_mass_kg, and 0 with 0");
    }
    if (auto v = f.number("deflection_rad", Sign::kPositive)) {
      if (*v >= 2.5) f.reject("deflection_rad", "must be below 2.5 rad");
      s.deflection_rad = *v;
    }
    if (auto v = f.number("hold_s", Sign::kNonNegative)) {
      if (*v >= s.duration_s) f.reject("hold_s", "must come before the end (duration_s)");
      s.hold_s = *v;
    } else {
      s.hold_s = std::min(s.hold_s, s.duration_s / 4);  // a short run still swings
    }
  }
  if (s.experiment == "servo") {
    // The firmware's loop runs in the sample interrupt: at most 1000 Hz, at
    // most BP_SERVO_MAX_ORDER poles (docs/servo.md).
    if (s.sample_rate_hz > 1000) {
      f.reject("sample_rate_hz",
               "must be at most 1000 Hz for a servo run (the firmware's loop "
               "runs in the sample interrupt)");
    }
    const std::string text = f.required_string("controller");
    try {
      s.controller = parse_controller(text);
      const std::size_t poles = difference_equation(s.controller).a.size() - 1;
      if (poles > BP_SERVO_MAX_ORDER) {
        throw Error(fmt::format("has {} poles; the logging firmware runs at most {}", poles,
                                BP_SERVO_MAX_ORDER));
      }
    } catch (const Error& err) {
      f.reject("controller", err.what());
    }
    if (auto v = f.number("step_rad")) {
      if (*v == 0 || std::abs(*v) > 100) f.reject("step_rad", "must be non-zero, at most 100 rad");
      s.step_rad = *v;
    }
  }
  for (std::string& w : f.unknown_keys(known)) e.warnings.push_back(std::move(w));
  return e;
}

}  // namespace

namespace {

// A log given where an experiment file goes (`capture --experiment run.csv`):
// named as such, with the experiment file it was run from when it says.
void refuse_a_log(std::string_view text, const std::string& name) {
  const std::string first = fmt::format("# format = {}", kLogFormat);
  if (text.substr(0, first.size()) != first) return;
  std::string experiment = "?", from;
  try {
    const Log log = parse_log(text, name);
    experiment = log.experiment;
    from = log.meta("experiment_file").value_or("");
  } catch (const Error&) {
    // A damaged log is still a log.
  }
  throw Error(fmt::format(
      "{}:1: is a boram log (experiment = {}), not an experiment file: give --experiment the TOML "
      "file a run is made from{}",
      name, experiment, from.empty() ? std::string() : " (this log's was " + from + ")"));
}

}  // namespace

Experiment parse_experiment(std::string_view text, const std::string& name) {
  refuse_a_log(text, name);
  return from_fields(TomlFields::parse(text, name));
}

Experiment read_experiment(const std::string& path) {
  std::string text;
  try {
    text = read_file(path);
  } catch (const Error&) {
    // TomlFields::load names a file it cannot read.
  }
  refuse_a_log(text, path);
  return from_fields(TomlFields::load(path));
}

}  // namespace boram
