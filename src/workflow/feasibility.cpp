#include "workflow/feasibility.hpp"

#include <fmt/format.h>

#include <cmath>

#include "core/error.hpp"

namespace boram::workflow {

std::string to_string(Culprit c) {
  switch (c) {
    case Culprit::kSurvived:
      return "survived";
    case Culprit::kController:
      return "controller";
    case Culprit::kModel:
      return "model";
    case Culprit::kPhysicalLimit:
      return "physical limit";
    case Culprit::kUndetermined:
      break;
  }
  return "undetermined";
}

FeasibilityVerdict judge_feasibility(const BalanceDesign& design, const LqrWeights& weights,
                                     const ParamSet& params, const ParamSet& plant_set,
                                     const ClosedLoopSetup& setup, const Scenario& scenario,
                                     const ClosedLoopResult& run,
                                     const FeasibilityRequest& request) {
  FeasibilityVerdict v;
  v.truth_known = request.truth_known;
  v.stayed_up = run.stayed_up;
  v.fall_time_s = run.fall_time_s;
  FeasibilityPlant plant;
  try {
    plant = feasibility_plant(setup.plant_robot, setup.sim);
  } catch (const Error& e) {
    throw e.within(plant_set.files());
  }
  v.stall_cg_limit_rad = stall_cg_limit_rad(plant);

  // The oracle starts where the designed loop was just before the theta step.
  const double t_step = scenario.theta_step_time_s;
  const TraceRow* at = nullptr;
  for (const TraceRow& row : run.trace) {
    if (row.t_s > t_step + 1e-9) break;
    at = &row;
  }
  if (at != nullptr && (run.stayed_up || run.fall_time_s > t_step) &&
      std::abs(at->theta_rad) < request.oracle.fall_threshold_rad) {
    v.oracle_start = {at->x_m, at->theta_rad, at->x_dot_m_s, at->theta_dot_rad_s};
    v.start_from_loop = true;
  }
  v.oracle = solve_feasibility(plant, scenario, v.oracle_start, request.oracle);
  if (v.oracle.status == FeasibilityStatus::kFeasible) {
    try {
      const BalanceDesign feedback =
          design_balance_controller(setup.plant_robot, v.oracle.interval_s, LqrWeights{});
      const DriveInverse inverse =
          drive_inverse(plant_hbridge(setup.sim), setup.plant_robot.supply_V);
      v.tracked =
          track_on_plant(v.oracle, scenario, setup.plant_robot, setup.sim, feedback, inverse);
    } catch (const Error&) {
      v.tracked.reset();  // no feedback designable on the plant's values: the oracle alone
    }
  }
  if (request.physical_limit) {
    v.cg_limit = find_physical_limit(plant, EnvelopeKind::kCgShift, request.oracle);
  }

  // The designed loop on its own model, and (truth known) gains from the plant's values.
  if (request.truth_known) {
    const ClosedLoopSetup own = closed_loop_setup(params, params);
    v.design_model_stayed_up =
        closed_loop_outcome(design, own.plant_robot, own.sim, scenario, own.options).stayed_up;
    const ClosedLoopSetup truth = closed_loop_setup(plant_set, plant_set);
    try {
      const BalanceDesign true_design =
          design_balance_controller(truth.design_robot, design.ts_s, weights);
      v.true_design_stayed_up =
          closed_loop_outcome(true_design, truth.plant_robot, truth.sim, scenario, truth.options)
              .stayed_up;
    } catch (const Error&) {
      v.true_design_stayed_up.reset();  // not designable from the plant's values
    }
  }

  const std::string where = request.truth_known ? "the plant" : "the model (the truth unknown)";
  if (run.stayed_up) {
    v.culprit = Culprit::kSurvived;
    v.reason = fmt::format("the designed loop stayed up on {}", where);
    if (v.oracle.status != FeasibilityStatus::kFeasible) {
      v.reason += fmt::format(" (the oracle: {}: {})", to_string(v.oracle.status), v.oracle.reason);
    }
    return v;
  }
  const std::string fell = fmt::format("the designed loop fell at {:.3f} s", run.fall_time_s);
  switch (v.oracle.status) {
    case FeasibilityStatus::kInfeasible:
      v.culprit = Culprit::kPhysicalLimit;
      v.reason = fmt::format("{}, and no input within the drive's limit survives on {}: {}", fell,
                             where, v.oracle.reason);
      return v;
    case FeasibilityStatus::kUndetermined:
      v.culprit = Culprit::kUndetermined;
      v.reason = fmt::format("{}; the oracle could not decide whether any input survives: {}", fell,
                             v.oracle.reason);
      return v;
    case FeasibilityStatus::kFeasible:
      break;
  }
  const std::string feasible = fmt::format(
      "a bounded input survives on {} (the oracle: peak |theta| {:.3f} rad, |u| "
      "{:.2f} V, defects {:.2g})",
      where, v.oracle.max_abs_theta_rad, v.oracle.max_abs_voltage_V, v.oracle.max_defect);
  if (v.true_design_stayed_up.value_or(false)) {
    v.culprit = Culprit::kModel;
    v.reason = fmt::format(
        "{}; gains designed from the plant's own values stay up, those from the design's model "
        "fall: {}",
        fell, feasible);
    return v;
  }
  v.culprit = Culprit::kController;
  v.reason = fmt::format("{}, but {}", fell, feasible);
  if (v.tracked) {
    v.reason += v.tracked->stayed_up
                    ? fmt::format(
                          "; that trajectory with LQR feedback around it stays up on the "
                          "plant itself{} (peak |theta| {:.3f} rad): a controller exists",
                          v.tracked->settled ? " and settles" : " (not settled)",
                          v.tracked->max_abs_theta_rad)
                    : "; followed on the plant itself with LQR feedback around it, it falls (the "
                      "oracle's averaged drive is not the plant's)";
  }
  if (v.true_design_stayed_up.has_value()) {
    v.reason += "; the LQR designed from the plant's own values falls too";
  }
  if (v.design_model_stayed_up.value_or(false)) {
    v.reason +=
        "; the design's model (host sim) predicted that it stays up: the model disagrees "
        "with the plant as well";
  }
  if (!request.truth_known) v.reason += "; whether the model is right cannot be judged here";
  return v;
}

}  // namespace boram::workflow
