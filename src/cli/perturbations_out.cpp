#include "cli/perturbations_out.hpp"

#include <fmt/format.h>

#include <cmath>
#include <thread>

#include "core/error.hpp"

namespace boram::cli {
namespace {

// At least this share of a perturbation's seeds must stay up
// (docs/balancing.md, "What a real robot has").
constexpr double kStandingShare = 0.95;

nlohmann::json outcome_json(const workflow::PerturbationOutcome& o) {
  return {{"name", o.name},
          {"key", o.key},
          {"value", o.value},
          {"runs", o.runs},
          {"stayed_up", o.stayed_up},
          {"stayed_up_fraction",
           o.runs ? static_cast<double>(o.stayed_up) / static_cast<double>(o.runs) : 0.0},
          {"worst_max_abs_theta_rad", o.worst_max_abs_theta_rad},
          {"max_saturation_fraction", o.max_saturation_fraction},
          {"first_fall_s",
           std::isfinite(o.first_fall_s) ? nlohmann::json(o.first_fall_s) : nlohmann::json()}};
}

nlohmann::json range_json(const workflow::SurvivedRange& r) {
  if (!r.stands) return {{"stands", false}};
  return {{"stands", true},
          {"extra_latency_s", r.extra_latency_s},
          {"K_scale_low", r.K_scale_low},
          {"K_scale_high", r.K_scale_high},
          {"R_scale_low", r.R_scale_low},
          {"R_scale_high", r.R_scale_high}};
}

void print_range(const char* what, const workflow::SurvivedRange& r) {
  if (!r.stands) {
    fmt::print("  {:<10} none: the nominal loop does not survive it\n", what);
    return;
  }
  fmt::print("  {:<10} extra latency {:>6.1f} ms; K x {:.3g} to {:.3g}; R x {:.3g} to {:.3g}\n",
             what, r.extra_latency_s * 1e3, r.K_scale_low, r.K_scale_high, r.R_scale_low,
             r.R_scale_high);
}

}  // namespace

void add_perturbation_options(CLI::App& sub, PerturbationOptions& o, bool perturbations) {
  sub.add_flag("--firmware-step", o.firmware_step,
               "Run the loop on the firmware's own control step (its Kalman filter on the "
               "plant's IMU through the ADC, with the plant's sensor noise, its float gains and "
               "8-bit duties, its sample-to-motor delay) instead of exact theta and theta_dot");
  sub.add_option("--imu", o.imu,
                 "The firmware build's IMU for its step: analog (the paper's ADXL203 and ADXRS300 "
                 "through the ADC) or mpu6050 (built with --imu mpu6050: the sensor's int16 "
                 "readings at the build's full scales, one period old)")
      ->capture_default_str()
      ->check(CLI::IsMember({"analog", "mpu6050"}));
  if (perturbations) {
    sub.add_flag("--perturbations", o.perturbations,
                 "Stand each perturbation a real robot has (CG and IMU +-1 deg, slope +-1 deg, "
                 "1 deg backlash, the supply at drive.supply_min_V, K and R +-10 %, 20 ms latency) "
                 "alone, standing "
                 "--standing-s over --seeds noise seeds, and the scenario over the same seeds, "
                 "on the firmware's step");
    sub.add_option("--seeds", o.seeds, "Noise seeds for --perturbations")
        ->capture_default_str()
        ->check(CLI::Range(1, 1000));
  }
  sub.add_flag("--nonlinear-margins", o.nonlinear_margins,
               "The margins of the loop that runs, by simulation on the firmware's step: the "
               "largest extra latency and the K and R factors it survives, standing and through "
               "the scenario");
  sub.add_option("--standing-s", o.standing_s,
                 "How long the standing runs of --perturbations and --nonlinear-margins last, s")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 600.0));
}

PerturbationRuns run_perturbations(const PerturbationOptions& o, const BalanceDesign& design,
                                   workflow::ClosedLoopSetup& setup, const ParamSet& params,
                                   const Scenario& scenario) {
  PerturbationRuns runs;
  if (o.imu != "analog" && !(o.firmware_step || o.perturbations || o.nonlinear_margins)) {
    throw Error(
        fmt::format("--imu {}: only the firmware's step reads an IMU; add --firmware-step, "
                    "--perturbations or --nonlinear-margins",
                    o.imu));
  }
  if (o.firmware_step || o.perturbations || o.nonlinear_margins) {
    workflow::use_firmware_step(setup, design, params, o.imu == "mpu6050");
  }
  const unsigned threads = std::max(1u, std::thread::hardware_concurrency());
  if (o.perturbations) {
    runs.report = workflow::check_perturbations(
        design, setup,
        workflow::standard_perturbations(lowest_supply_V(setup.design_robot),
                                         inertia_split(setup.plant_robot).drive_kgm2 > 0),
        scenario, o.standing_s, o.seeds, threads);
  }
  if (o.nonlinear_margins) {
    runs.margins = workflow::nonlinear_margins(design, setup, scenario, o.standing_s, threads);
  }
  return runs;
}

void print_perturbation_runs(const PerturbationRuns& runs) {
  if (runs.report) {
    const workflow::PerturbationReport& r = *runs.report;
    fmt::print(
        "\nPerturbations, each alone, standing {} s on the firmware's step, over {} noise "
        "seeds:\n",
        r.standing_s, r.seeds);
    fmt::print("  {:<22} {:>9} {:>14}\n", "perturbation", "stayed up", "max |theta|");
    for (const workflow::PerturbationOutcome& o : r.standing) {
      fmt::print("  {:<22} {:>4}/{:<4} {:>10.4f} rad\n", o.name, o.stayed_up, o.runs,
                 o.worst_max_abs_theta_rad);
    }
    fmt::print("  {:<22} {:>4}/{:<4} {:>10.4f} rad\n", "the scenario", r.scenario.stayed_up,
               r.scenario.runs, r.scenario.worst_max_abs_theta_rad);
  }
  if (runs.margins) {
    fmt::print("\nNonlinear margins (the firmware's step; each alone, to 1 ms and 1 %):\n");
    print_range("standing", runs.margins->standing);
    print_range("scenario", runs.margins->scenario);
    fmt::print("  the scenario's time in saturation: {:.1f} %\n",
               100 * runs.margins->scenario_saturation_fraction);
  }
}

void warn_perturbation_runs(const PerturbationRuns& runs, const std::string& where) {
  if (runs.report) {
    for (const workflow::PerturbationOutcome& o : runs.report->standing) {
      if (static_cast<double>(o.stayed_up) < kStandingShare * static_cast<double>(o.runs)) {
        fmt::print(stderr,
                   "warning: {}: with {} the robot stands only {} of {} seeds (the first falls "
                   "at {:.2f} s)\n",
                   where, o.name, o.stayed_up, o.runs, o.first_fall_s);
      }
    }
  }
  const double saturated = runs.margins ? runs.margins->scenario_saturation_fraction : 0;
  if (saturated > workflow::kSaturationWarningShare) {
    fmt::print(stderr,
               "warning: {}: the loop spends {:.0f} % of the scenario in saturation (above {:.0f} "
               "%): it runs on the supply's limit, not on its design\n",
               where, 100 * saturated, 100 * workflow::kSaturationWarningShare);
  }
}

void add_perturbation_json(const PerturbationRuns& runs, nlohmann::json& j) {
  if (runs.report) {
    nlohmann::json standing = nlohmann::json::array();
    for (const workflow::PerturbationOutcome& o : runs.report->standing) {
      standing.push_back(outcome_json(o));
    }
    j["perturbations"] = {{"standing_s", runs.report->standing_s},
                          {"seeds", runs.report->seeds},
                          {"standing", standing},
                          {"scenario", outcome_json(runs.report->scenario)}};
  }
  if (runs.margins) {
    j["nonlinear_margins"] = {
        {"standing_s", runs.margins->standing_s},
        {"standing", range_json(runs.margins->standing)},
        {"scenario", range_json(runs.margins->scenario)},
        {"scenario_saturation_fraction", runs.margins->scenario_saturation_fraction}};
  }
}

}  // namespace boram::cli
