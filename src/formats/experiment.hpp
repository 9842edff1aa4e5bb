// Experiment files (TOML, docs/formats.md): what the logging firmware
// is told to do and what the log must record about the set-up. Read by
// `boram synth` and `boram capture`; validated like parameter files (errors
// name the file, line, key and value; unknown keys warn).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/synth.hpp"

namespace boram {

inline constexpr std::string_view kExperimentFormat = "boram-experiment/1";

struct Experiment {
  std::string path;
  ExperimentSpec spec;
  std::vector<std::string> warnings;  // unknown keys, keys that do not apply
  // The set-up the log records, when the file states it (any experiment):
  // `supply_V` > 0, the motor supply; `encoder_cpr`, a positive whole number
  // of encoder counts per wheel revolution. `boram capture` takes them from
  // here, from parameter files or from its flags (docs/firmware.md).
  std::optional<double> supply_V;
  std::string supply_V_where;  // "FILE:LINE"
  std::optional<int> encoder_cpr;
  std::string encoder_cpr_where;
};

// Rules: `format`, `experiment` (drop-weight | torque-speed | validation |
// imu | swing | servo | free), `sample_rate_hz` > 0 and `duration_s` > 0 are required;
// `pwm_hz` is 31370 or 3921 (default 31370); torque-speed needs `duties`
// (each non-zero, in [-1, 1]), `step_s` > 0 and `rest_s` >= 0, and a duration
// that holds every step; validation needs `duties` (each in [-1, 1], 0
// allowed, at most 16: BP_MAX_SEGMENTS) and `segment_s` (one positive
// duration per duty, at most 65535 samples each), whose sum fits in
// `duration_s`; drop-weight needs `load_mass_kg` > 0 and `pulley_radius_m` > 0
// (optional, for synthetic runs: `drop_m` > 0, `release_s` >= 0 before the
// end, `wheel` "left" | "right"; for the back-emf channel on A5:
// `emf_divider_gain` in (0, 1), `emf_wheel` "left" | "right", default the
// `wheel`); imu takes optional `still_s`,
// `tilt_amplitude_rad`, `tilt_period_s`, `tilt_fast_period_s`; swing takes
// `added_mass_kg` >= 0 and `added_mass_distance_m` >= 0 together (both 0 or
// both positive) and, for synthetic runs, `deflection_rad` in (0, 2.5) and
// `hold_s` >= 0 before the end (default 1 s, or a quarter of a shorter run);
// servo needs `controller` ("p:GAIN" or "zpk:GAIN:ZEROS:POLES", at most
// BP_SERVO_MAX_ORDER poles) and takes `step_rad` (non-zero, default pi/2),
// at most 1000 Hz. Throws boram::Error.
Experiment read_experiment(const std::string& path);
Experiment parse_experiment(std::string_view text, const std::string& name);

}  // namespace boram
