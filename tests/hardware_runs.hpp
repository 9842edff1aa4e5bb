// Bench runs of the bundled hardware model (datasets/boram-paper/sim-hardware.toml)
// through the switching simulation (core/plant.hpp) as MotorRun's: the truth
// the motor-and-drive fit and its cross-validation are checked against.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/motor_model_fit.hpp"
#include "core/plant.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"

namespace boram::test {

struct Hardware {
  RobotParams robot;
  SimulationParams sim;
};

inline Hardware bundled_hardware() {
  ParamSet p =
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/sim-hardware.toml"});
  return {robot_params(p), simulation_params(p)};
}

// The given duty schedule (duty, seconds) on both motors, sampled at 500 Hz;
// the right wheel's encoder.
inline MotorRun hardware_run(const Hardware& hw,
                             const std::vector<std::pair<double, double>>& schedule, double pwm_hz,
                             std::uint64_t seed) {
  Plant plant(hw.robot, hw.sim, Apparatus{}, seed);
  MotorRun run;
  run.source = "simulated run";
  run.pwm_hz = pwm_hz;
  run.supply_V = hw.robot.supply_V;
  run.encoder_resolution_rad = 2 * kPi / hw.sim.sensors.encoder_cpr;
  const double dt = 0.002;
  double t = 0;
  for (const auto& [duty, seconds] : schedule) {
    const int rows = static_cast<int>(std::lround(seconds / dt));
    for (int k = 0; k < rows; ++k) {
      SensorReading s = plant.sense();
      run.t_s.push_back(t);
      run.duty.push_back(duty);
      run.angle_rad.push_back(static_cast<double>(s.encoder_counts[1]) *
                              run.encoder_resolution_rad);
      DriveInput in = DriveInput::duties(duty, duty);
      in.pwm_hz = pwm_hz;
      plant.step(dt, in);
      t += dt;
    }
  }
  return run;
}

// The paper's torque-speed run: a second at rest, then duties 0.333, 0.556,
// 0.778 and 1.0, each for 3 s followed by a 4 s braked rest.
inline std::vector<std::pair<double, double>> paper_schedule() {
  std::vector<std::pair<double, double>> s = {{0, 1.0}};
  for (double d : {0.333, 0.556, 0.778, 1.0}) {
    s.push_back({d, 3.0});
    s.push_back({0, 4.0});
  }
  return s;
}

}  // namespace boram::test
