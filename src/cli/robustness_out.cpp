#include "cli/robustness_out.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <thread>

#include "cli/ranges.hpp"

namespace boram::cli {

void add_robustness_options(CLI::App& sub, RobustnessOptions& o, const std::string& what) {
  sub.add_option("--robustness", o.samples,
                 "Also run this many plants drawn around the files' values (each value with a "
                 "_stddev key: the fits' uncertainties, hand-written tolerances) under the same "
                 "gains through " +
                     what + ", and report how many stay up")
      ->check(plausible("robustness.samples"));
  sub.add_option("--seed", o.seed, "Seed of the robustness draws (same seed, same plants)")
      ->capture_default_str();
  sub.add_flag("--perturbed", o.perturbed,
               "With --robustness: each plant also draws what a real robot has, uniformly: CG "
               "offset, IMU tilt and slope within +-1 deg, backlash up to 1 deg (drive-on-body "
               "plants), the supply down to drive.supply_min_V, up to 20 ms more latency")
      ->needs("--robustness");
}

RobustnessRun run_robustness(const RobustnessOptions& o, const BalanceDesign& design,
                             const workflow::ClosedLoopSetup& setup, const ParamSet& plant_set,
                             const Scenario& scenario) {
  RobustnessRun run;
  run.seed = o.seed;
  const auto t0 = std::chrono::steady_clock::now();
  run.result =
      workflow::sample_robustness(design, setup, plant_set, scenario, o.samples, o.seed,
                                  std::max(1u, std::thread::hardware_concurrency()), o.perturbed);
  run.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return run;
}

void print_robustness(const RobustnessRun& run) {
  const workflow::RobustnessResult& r = run.result;
  const std::size_t n = r.samples.size();
  fmt::print(
      "\nRobustness: {} plants drawn around the files' values, under the same gains, through the "
      "same scenario (seed {}, {:.1f} s):\n",
      n, run.seed, run.wall_s);
  for (const workflow::UncertainValue& v : r.values) {
    fmt::print("  {:<38} {:.6g} +- {:.2g} ({:.2g} %)\n", v.key, v.nominal, v.stddev,
               100 * v.stddev / v.nominal);
  }
  if (r.K_R_correlation != 0) {
    fmt::print("  K and R drawn with their fit's correlation {:.3f}\n", r.K_R_correlation);
  }
  for (std::size_t i = 0; i < r.perturbation_keys.size(); ++i) {
    fmt::print("  {:<38} uniform in [{:.4g}, {:.4g}]\n", r.perturbation_keys[i],
               r.perturbation_low[i], r.perturbation_high[i]);
  }
  fmt::print("  stayed up            {} of {} ({:.1f} %)\n", r.stayed_up, n,
             100.0 * static_cast<double>(r.stayed_up) / static_cast<double>(n));
  const workflow::RobustnessSample& w = r.samples[r.worst];
  if (w.stayed_up) {
    fmt::print("  worst                max |theta| {:.4f} rad, at:\n", w.max_abs_theta_rad);
  } else {
    fmt::print("  worst                fell at {:.3f} s, at:\n", w.fall_time_s);
  }
  for (std::size_t i = 0; i < r.values.size(); ++i) {
    fmt::print("    {:<36} {:.6g} ({:+.2f} sigma)\n", r.values[i].key, w.values[i],
               (w.values[i] - r.values[i].nominal) / r.values[i].stddev);
  }
  for (std::size_t i = 0; i < r.perturbation_keys.size(); ++i) {
    fmt::print("    {:<36} {:.4g}\n", r.perturbation_keys[i], w.perturbations[i]);
  }
}

nlohmann::json robustness_json(const RobustnessRun& run) {
  const workflow::RobustnessResult& r = run.result;
  const workflow::RobustnessSample& w = r.samples[r.worst];
  nlohmann::json values = nlohmann::json::array();
  nlohmann::json worst = nlohmann::json::object();
  for (std::size_t i = 0; i < r.values.size(); ++i) {
    values.push_back({{"key", r.values[i].key},
                      {"nominal", r.values[i].nominal},
                      {"stddev", r.values[i].stddev}});
    worst[r.values[i].key] = w.values[i];
  }
  nlohmann::json perturbations = nlohmann::json::array();
  nlohmann::json worst_perturbations = nlohmann::json::object();
  for (std::size_t i = 0; i < r.perturbation_keys.size(); ++i) {
    perturbations.push_back({{"key", r.perturbation_keys[i]},
                             {"low", r.perturbation_low[i]},
                             {"high", r.perturbation_high[i]}});
    worst_perturbations[r.perturbation_keys[i]] = w.perturbations[i];
  }
  return {{"samples", r.samples.size()},
          {"stayed_up", r.stayed_up},
          {"stayed_up_fraction",
           static_cast<double>(r.stayed_up) / static_cast<double>(r.samples.size())},
          {"seed", run.seed},
          {"values", values},
          {"K_R_correlation", r.K_R_correlation},
          {"perturbed", !r.perturbation_keys.empty()},
          {"perturbations", perturbations},
          {"worst",
           {{"stayed_up", w.stayed_up},
            {"fall_time_s", w.stayed_up ? nlohmann::json(nullptr) : nlohmann::json(w.fall_time_s)},
            {"max_abs_theta_rad", w.max_abs_theta_rad},
            {"values", worst},
            {"perturbations", worst_perturbations}}}};
}

}  // namespace boram::cli
