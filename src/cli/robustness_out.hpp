// `--robustness N` and `--seed S`, which `simulate`, `gains` and `report`
// share: the flags, the sampling run (workflow/closed_loop.hpp) with its
// wall time, and its text and JSON.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "workflow/closed_loop.hpp"

namespace boram::cli {

struct RobustnessOptions {
  std::size_t samples = 0;  // 0: no sampling
  std::uint64_t seed = 1;
  bool perturbed = false;  // --perturbed: draw what a real robot has too
};

// Adds --robustness and --seed; `what` says what the samples run through.
void add_robustness_options(CLI::App& sub, RobustnessOptions& o, const std::string& what);

struct RobustnessRun {
  workflow::RobustnessResult result;
  std::uint64_t seed = 1;
  double wall_s = 0;
};

// The samples on every core of the machine.
RobustnessRun run_robustness(const RobustnessOptions& o, const BalanceDesign& design,
                             const workflow::ClosedLoopSetup& setup, const ParamSet& plant_set,
                             const Scenario& scenario);

// The text block: each value with its spread, the count that stayed up and
// the worst sample's values in standard deviations from the files'.
void print_robustness(const RobustnessRun& run);

// {samples, stayed_up, stayed_up_fraction, seed, values: [{key, nominal,
// stddev}], K_R_correlation, worst: {stayed_up, fall_time_s (null when it
// stayed up), max_abs_theta_rad, values: {key: value}}}.
nlohmann::json robustness_json(const RobustnessRun& run);

}  // namespace boram::cli
