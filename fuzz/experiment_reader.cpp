// The experiment file reader (src/formats/experiment.hpp) on arbitrary text.
// Either it throws boram::Error naming the file and line (or the missing
// key), or the experiment keeps every rule of docs/formats.md.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

#include "check.hpp"
#include "core/error.hpp"
#include "formats/experiment.hpp"
#include "formats/log.hpp"

namespace {

using boram::fuzz::check;

constexpr std::array<std::string_view, 1> kFileLevel = {"missing required key '"};

bool finite_positive(double v) { return std::isfinite(v) && v > 0; }
bool finite_non_negative(double v) { return std::isfinite(v) && v >= 0; }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::string name = "fuzz.toml";
  boram::Experiment e;
  try {
    e = boram::parse_experiment(text, name);
  } catch (const boram::Error& err) {
    boram::fuzz::check_error_names_file(err.what(), name, boram::fuzz::line_count(text),
                                        kFileLevel);
    return 0;
  }
  const boram::ExperimentSpec& s = e.spec;
  check(e.path == name, "path");
  check(std::find(boram::kLogExperiments.begin(), boram::kLogExperiments.end(), s.experiment) !=
            boram::kLogExperiments.end(),
        "experiment '" + s.experiment + "'");
  check(finite_positive(s.sample_rate_hz) && s.sample_rate_hz <= 20000, "sample_rate_hz");
  check(finite_positive(s.duration_s), "duration_s");
  check(s.pwm_hz == 31370 || s.pwm_hz == 3921, "pwm_hz");
  if (s.experiment == "torque-speed") {
    check(!s.duties.empty(), "no duties");
    for (double d : s.duties) check(std::isfinite(d) && d != 0 && std::fabs(d) <= 1, "a duty");
    check(finite_positive(s.step_s) && finite_non_negative(s.rest_s), "step_s, rest_s");
    const double needed = static_cast<double>(s.duties.size()) * (s.step_s + s.rest_s) - s.rest_s;
    check(s.duration_s >= needed - 1e-9, "duration shorter than the steps");
  }
  if (s.experiment == "validation") {
    check(!s.duties.empty() && s.duties.size() <= 16, "number of segments");
    check(s.segment_s.size() == s.duties.size(), "one segment_s per duty");
    double total = 0;
    for (std::size_t i = 0; i < s.duties.size() && i < s.segment_s.size(); ++i) {
      check(std::isfinite(s.duties[i]) && std::fabs(s.duties[i]) <= 1, "a duty");
      check(finite_positive(s.segment_s[i]), "a segment");
      check(s.segment_s[i] * s.sample_rate_hz <= 65535.5, "a segment beyond 65535 samples");
      check(s.segment_s[i] * s.sample_rate_hz >= 1, "a segment shorter than one sample");
      total += s.segment_s[i];
    }
    check(s.duration_s >= total - 1e-9, "duration shorter than the segments");
  }
  if (s.experiment == "drop-weight") {
    check(finite_positive(s.load_mass_kg) && finite_positive(s.pulley_radius_m), "drop set-up");
    check(finite_positive(s.drop_m) && finite_non_negative(s.release_s), "drop_m, release_s");
    check(s.release_s < s.duration_s, "release after the end");
    check(s.drop_wheel == 0 || s.drop_wheel == 1, "wheel");
  }
  if (s.experiment == "imu") {
    check(finite_non_negative(s.still_s) && finite_non_negative(s.tilt_amplitude_rad) &&
              s.tilt_amplitude_rad < 1.2 && finite_positive(s.tilt_period_s) &&
              finite_positive(s.tilt_fast_period_s),
          "imu set-up");
  }
  for (const std::string& w : e.warnings) {
    check(w.rfind(name + ":", 0) == 0, "warning does not name the file: " + w);
  }
  return 0;
}
