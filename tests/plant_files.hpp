// Parameter and experiment files of simulated plants for the end-to-end
// tests that run `boram synth` on them.
#pragma once

#include <fmt/format.h>

#include <string>

#include "cli_runner.hpp"

namespace boram::testing {

// A fast motor on the simulated L293D (every PWM period, L/R = 0.1 ms): K =
// 0.25 N m/A, R = 5 ohm, J = 0.001 kg m^2 (J R / K^2 = 0.08 s), tau_f =
// 0.005 N m, 7.4 V, 360 counts per turn, no driver drop (so that the 100 %
// step, never switched, is eq. 26 with v = supply_V and gives K and R back).
inline std::string fast_motor_plant(const TempDir& dir, const std::string& decay) {
  const std::string path = dir.file("fast-" + decay + ".toml");
  write_text(path, fmt::format(R"(format = "boram-params/1"
[body]
mass_kg = 0.462
inertia_kgm2 = 0.002
cg_distance_m = 0.06
[wheel]
mass_kg = 0.0295
radius_m = 0.041
[motor]
torque_constant_Nm_per_A = 0.25
resistance_ohm = 5.0
inertia_kgm2 = 0.001
friction_torque_Nm = 0.005
[drive]
supply_V = 7.4
pwm_hz = 3921
[sensors]
encoder_cpr = 360
[environment]
gravity_m_s2 = 9.81
[simulation]
pwm_switching = true
pwm_decay = "{}"
inductance_H = 0.0005
driver_drop_V = 0
encoder_cpr = 360
)",
                               decay));
  return path;
}

// The paper's torque-speed experiment at `pwm_hz`: its first step at the
// log's first row.
inline std::string torque_speed_experiment(const TempDir& dir, int pwm_hz) {
  const std::string path = dir.file(fmt::format("ts-{}.toml", pwm_hz));
  write_text(path, fmt::format(R"(format = "boram-experiment/1"
experiment = "torque-speed"
sample_rate_hz = 500
duration_s = 28
pwm_hz = {}
duties = [0.333, 0.556, 0.778, 1.0]
step_s = 3.0
rest_s = 4.0
)",
                               pwm_hz));
  return path;
}

// The bundled hardware model (datasets/boram-paper/sim-hardware.toml: K =
// 0.9454 N m/A, R = 229.2 ohm, a 1 V driver drop, L = 15 mH) with the
// L293D's fast decay instead of its slow: at 31.37 kHz the 0.333 step is
// inside the dead band (the wheel never moves), at 3.92 kHz it turns.
inline std::string high_resistance_fast_decay_plant(const TempDir& dir) {
  std::string text = read_text(source_path("datasets/boram-paper/sim-hardware.toml"));
  const std::string slow = "pwm_decay = \"slow\"";
  text.replace(text.find(slow), slow.size(), "pwm_decay = \"fast\"");
  const std::string path = dir.file("high-resistance-fast-decay.toml");
  write_text(path, text);
  return path;
}

}  // namespace boram::testing
