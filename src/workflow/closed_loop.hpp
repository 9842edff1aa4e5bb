// The closed loop as `boram simulate` sets it up from parameter files, and
// its robustness to the uncertainty of those files' values: the plant
// sampled around them, the controller held (the header's gains do not change
// with the robot they meet).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/closed_loop.hpp"
#include "core/robustness.hpp"
#include "formats/params.hpp"

namespace boram::workflow {

using boram::RobustnessResult;
using boram::RobustnessSample;
using boram::UncertainValue;

// The design's robot, the plant (the design's files with the plant's layered
// on top: its [simulation] table, and with a [drive_model] the averaged
// L293D and each wheel's identified motor), and the controller's drive
// inverse from the design's [drive_model], as the firmware's header has it.
struct ClosedLoopSetup {
  RobotParams design_robot, plant_robot;
  SimulationParams sim;
  ClosedLoopOptions options;
  std::string plant_drive;  // "ideal", "switching" or "averaged <structure>"
};
ClosedLoopSetup closed_loop_setup(const ParamSet& params, const ParamSet& plant_set);

// The plant's values with a positive standard deviation in `plant_set`, in a
// fixed order (body, wheel, motor, drive).
std::vector<UncertainValue> uncertain_values(const ParamSet& plant_set);

// `count` draws of `values` from their normal distributions, K and R
// (when both are there) with the correlation `K_R_correlation`, each value
// kept positive (a draw at or below zero is drawn again); the same for the
// same seed.
std::vector<std::vector<double>> draw_values(const std::vector<UncertainValue>& values,
                                             double K_R_correlation, std::size_t count,
                                             std::uint64_t seed);

// `plant` and `sim` with one draw of `values` put in: each wheel's own K and
// R ([drive_model.left/right]) move by the same factor as the common ones.
void apply_values(const std::vector<UncertainValue>& values, const std::vector<double>& draw,
                  RobotParams& plant, SimulationParams& sim);

// `count` plants drawn from the values' normal distributions (each value kept
// positive: a draw at or below zero is drawn again), each run through
// `scenario` under `design` with the setup's controller options, on up to
// `threads` threads. The draws depend only on `seed`, not on the threads.
// `perturbed`: each sample also draws what a real robot has
// (workflow/perturbations.hpp, perturbation_ranges), uniformly. Throws
// boram::Error when nothing is drawn (no value with a standard deviation and
// not `perturbed`).
RobustnessResult sample_robustness(const BalanceDesign& design, const ClosedLoopSetup& setup,
                                   const ParamSet& plant_set, const Scenario& scenario,
                                   std::size_t count, std::uint64_t seed, unsigned threads,
                                   bool perturbed = false);

}  // namespace boram::workflow
