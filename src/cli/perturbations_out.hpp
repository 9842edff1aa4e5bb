// `--firmware-step`, `--perturbations` and `--nonlinear-margins`, which
// `simulate` and `gains` share: the flags, the runs (workflow/perturbations.hpp)
// and their text and JSON.
#pragma once

#include <CLI/CLI.hpp>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "workflow/perturbations.hpp"

namespace boram::cli {

struct PerturbationOptions {
  bool firmware_step = false;  // the loop runs the firmware's own control step
  std::string imu = "analog";  // --imu: the build's sensor, "analog" or "mpu6050"
  bool perturbations = false;  // each of standard_perturbations alone, over seeds
  bool nonlinear_margins = false;
  std::size_t seeds = 20;
  double standing_s = 10;
};

// `perturbations` false leaves out --perturbations and --seeds (gains has
// only the margins).
void add_perturbation_options(CLI::App& sub, PerturbationOptions& o, bool perturbations);

struct PerturbationRuns {
  std::optional<workflow::PerturbationReport> report;
  std::optional<workflow::NonlinearMargins> margins;
};

// Runs what the options ask for on every core, the loop set to the firmware's
// step first when any of them is asked.
PerturbationRuns run_perturbations(const PerturbationOptions& o, const BalanceDesign& design,
                                   workflow::ClosedLoopSetup& setup, const ParamSet& params,
                                   const Scenario& scenario);

// The text blocks, and warnings on stderr for a perturbation survived in fewer
// than 95 % of its seeds and a scenario spending more than
// kSaturationWarningShare in saturation (`where`: the files).
void print_perturbation_runs(const PerturbationRuns& runs);
void warn_perturbation_runs(const PerturbationRuns& runs, const std::string& where);

// "perturbations": {standing_s, seeds, standing: [{name, key, value, runs,
// stayed_up, stayed_up_fraction, worst_max_abs_theta_rad, first_fall_s}],
// scenario: {...}}; "nonlinear_margins": {standing_s, standing: {stands,
// extra_latency_s, K_scale_low, K_scale_high, R_scale_low, R_scale_high},
// scenario: {...}, scenario_saturation_fraction}.
void add_perturbation_json(const PerturbationRuns& runs, nlohmann::json& j);

}  // namespace boram::cli
