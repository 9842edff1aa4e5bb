// Logs (docs/formats.md) from the ideal actuator's closed-form
// traces (core/torque_speed_synth.hpp), for tests and benchmarks.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/torque_speed_synth.hpp"
#include "io/log.hpp"

namespace boram {

// One wheel's trace as a log: t_s, seq, enc_<wheel>, duty_<wheel> (the other
// wheel's columns absent), with format, experiment, encoder_cpr,
// sample_period_s and `extra` metadata (e.g. supply_V, pwm_hz, load_mass_kg).
Log synthetic_log(const SynthTrace& trace, const std::string& experiment, int encoder_cpr,
                  double sample_period_s,
                  const std::vector<std::pair<std::string, std::string>>& extra,
                  const std::string& wheel = "left");

}  // namespace boram
