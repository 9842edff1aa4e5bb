#include "workflow/cross_validation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace boram::workflow {
namespace {

// What check_runs in the fit asks of every run.
constexpr std::size_t kMinRows = 20;
constexpr double kMinTravel_counts = 10;

double span_counts(const MotorRun& run, std::size_t begin, std::size_t end) {
  auto [lo, hi] = std::minmax_element(run.angle_rad.begin() + static_cast<std::ptrdiff_t>(begin),
                                      run.angle_rad.begin() + static_cast<std::ptrdiff_t>(end));
  return (*hi - *lo) / run.encoder_resolution_rad;
}

std::string joined_sources(const std::vector<MotorRun>& runs) {
  std::string out;
  for (const MotorRun& r : runs) out += (out.empty() ? "" : "; ") + r.source;
  return out;
}

// The model fitted on `training`, simulated open loop from rest over each
// run of `testing` under its recorded duties, the speeds compared.
CrossValidationFold run_fold(const std::vector<MotorRun>& training,
                             const std::vector<MotorRun>& testing, const WheelMechanics& mech,
                             const CrossValidationOptions& options,
                             std::vector<std::string>& warnings) {
  CrossValidationFold fold;
  fold.fitted_on = joined_sources(training);
  fold.held_out = joined_sources(testing);
  MotorModelFit fit;
  // A fold is judged by its prediction, not by its error bars: no refits at
  // other encoder phases.
  MotorModelOptions motor = options.motor;
  motor.quantisation_replicates = 0;
  try {
    fit = fit_motor_model(training, mech, motor);
  } catch (const Error& e) {
    throw e.within(fmt::format("cross-validation: the fit on {} was refused", fold.fitted_on));
  }
  for (const std::string& w : fit.warnings) warnings.push_back("cross-validation fold: " + w);
  const StructureFit& best = fit.candidates[fit.chosen];
  fold.structure = best.structure;
  fold.K_Nm_per_A = best.model.motor.K_Nm_per_A;
  fold.R_ohm = best.model.motor.R_ohm;
  fold.training_rmse_counts = best.rmse_counts;
  std::vector<SpeedComparison> comparisons;
  for (const MotorRun& run : testing) {
    WheelModel model = best.model;
    model.supply_V = run.supply_V;
    const WheelTrace predicted = simulate_run(model, run, false);
    std::vector<double> measured(run.angle_rad.size());
    for (std::size_t i = 0; i < measured.size(); ++i) {
      measured[i] = run.angle_rad[i] - run.angle_rad.front();
    }
    CrossValidationPart part;
    part.source = run.source;
    const double period_s = (run.t_s.back() - run.t_s.front()) /
                            static_cast<double>(std::max<std::size_t>(run.t_s.size() - 1, 1));
    const int half =
        options.half_window > 0 ? options.half_window : validation_half_window_rows(period_s);
    try {
      part.comparison = compare_speeds(centred_speed(run.t_s, measured, half),
                                       centred_speed(run.t_s, predicted.angle_rad, half));
    } catch (const Error& e) {
      throw e.within(run.source);
    }
    comparisons.push_back(part.comparison);
    fold.parts.push_back(std::move(part));
  }
  fold.comparison = pool(comparisons);
  return fold;
}

}  // namespace

std::optional<std::size_t> rest_split_row(const MotorRun& run) {
  const std::size_t n = run.t_s.size();
  if (n < 2 * kMinRows || run.duty.size() != n || run.angle_rad.size() != n ||
      !(run.encoder_resolution_rad > 0)) {
    return std::nullopt;
  }
  const double middle = 0.5 * (run.t_s.front() + run.t_s.back());
  std::optional<std::size_t> best;
  for (std::size_t i = kMinRows; i + kMinRows <= n; ++i) {
    if (run.duty[i] == run.duty[i - 1]) continue;
    // At rest: the encoder stood still (to a count) over the window before.
    if (run.t_s[i] - run.t_s.front() < kRestWindowS) continue;
    std::size_t j = i;
    while (j > 0 && run.t_s[i] - run.t_s[j - 1] <= kRestWindowS + 1e-9) --j;
    if (span_counts(run, j, i) > kRestTolerance_counts) continue;
    if (span_counts(run, 0, i) < kMinTravel_counts || span_counts(run, i, n) < kMinTravel_counts) {
      continue;
    }
    if (!best || std::abs(run.t_s[i] - middle) < std::abs(run.t_s[*best] - middle)) best = i;
  }
  return best;
}

MotorRun run_rows(const MotorRun& run, std::size_t begin, std::size_t end,
                  const std::string& label) {
  MotorRun r = run;
  auto slice = [&](const std::vector<double>& v) {
    return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(begin),
                               v.begin() + static_cast<std::ptrdiff_t>(end));
  };
  r.t_s = slice(run.t_s);
  r.angle_rad = slice(run.angle_rad);
  r.duty = slice(run.duty);
  r.source = run.source + " " + label;
  return r;
}

CrossValidation cross_validate(const std::vector<MotorRun>& runs, const WheelMechanics& mech,
                               const CrossValidationOptions& options) {
  if (runs.empty()) throw Error("cross-validation needs at least one run");
  CrossValidation cv;
  if (!options.held_out.empty()) {
    cv.method = "held-out logs";
    cv.folds.push_back(run_fold(runs, options.held_out, mech, options, cv.warnings));
    cv.pooled = cv.folds.front().comparison;
    return cv;
  }
  cv.method = "2-fold over steps";
  std::vector<MotorRun> first, second;
  for (const MotorRun& run : runs) {
    const std::optional<std::size_t> split = rest_split_row(run);
    if (!split) {
      throw Error(fmt::format(
          "{}: cannot split the run for cross-validation: no change of duty with the wheel at "
          "rest (encoder still for {:g} s) that leaves motion on both sides (a run needs two "
          "steps or more, each after a braked rest)",
          run.source, kRestWindowS));
    }
    cv.split_time_s.push_back(run.t_s[*split] - run.t_s.front());
    first.push_back(
        run_rows(run, 0, *split, fmt::format("[0, {:.3g} s)", run.t_s[*split] - run.t_s.front())));
    second.push_back(run_rows(run, *split, run.t_s.size(),
                              fmt::format("[{:.3g} s, end]", run.t_s[*split] - run.t_s.front())));
  }
  cv.folds.push_back(run_fold(first, second, mech, options, cv.warnings));
  cv.folds.push_back(run_fold(second, first, mech, options, cv.warnings));
  std::vector<SpeedComparison> parts;
  for (const CrossValidationFold& f : cv.folds) {
    for (const CrossValidationPart& p : f.parts) parts.push_back(p.comparison);
  }
  cv.pooled = pool(parts);
  return cv;
}

}  // namespace boram::workflow
