// Cross-validation of the motor-and-drive fit (docs/drive-model.md): the model
// fitted on part of the data and judged, open loop, on the part it was not
// fitted on, as `boram validate` judges a parameter file on a log.
//
// - 2-fold over steps: each run is split at the change of duty nearest its
//   middle where the wheel is at rest (a braked rest has just ended, and the
//   encoder has not moved for kRestWindowS). The motor model is fitted on the
//   first halves of all runs and simulated from rest over the second halves
//   under their recorded duties, then the other way round; both folds pooled.
// - Held-out logs: fitted on every row of the runs, judged on other runs
//   (validation logs of the same PWM frequency).
//
// The fit in each fold is core/motor_model_fit.hpp's, with the structure
// chosen by BIC on that fold's training data among `motor.structures`.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "core/motor_model_fit.hpp"
#include "core/validation.hpp"
#include "workflow/motor_model.hpp"

namespace boram::workflow {

// How long the encoder must have stood still before a change of duty for the
// wheel to count as at rest there [s], and how far it may have moved [counts].
inline constexpr double kRestWindowS = 0.1;
inline constexpr double kRestTolerance_counts = 1;

// The row at which `run` is split for 2-fold cross-validation: a change of
// duty (duty[i] != duty[i-1]) where the encoder moved at most
// kRestTolerance_counts over the kRestWindowS before it, both halves hold at
// least 20 rows and move at least 10 counts (what the fit needs); among
// those, the one nearest the run's middle in time. nullopt when there is none.
std::optional<std::size_t> rest_split_row(const MotorRun& run);

// Rows [begin, end) of `run` as a run of its own, `label` appended to its source.
MotorRun run_rows(const MotorRun& run, std::size_t begin, std::size_t end,
                  const std::string& label);

struct CrossValidationOptions {
  MotorModelOptions motor;  // the fit in each fold (its structures are compared by BIC)
  // When given, validate on these (fitted on every row of the runs) instead
  // of 2-fold over steps.
  std::vector<MotorRun> held_out;
  // The speed estimator's half window in rows; 0: `boram validate`'s +-50 ms
  // at the run's own sample period.
  int half_window = 0;
};

struct CrossValidationPart {
  std::string source;  // the held-out run or half run
  SpeedComparison comparison;
};

struct CrossValidationFold {
  std::string fitted_on;                              // the training runs' sources, joined
  std::string held_out;                               // the held-out runs' sources, joined
  DriveStructure structure = DriveStructure::kIdeal;  // chosen on the training data
  double K_Nm_per_A = 0, R_ohm = 0;
  double training_rmse_counts = 0;
  std::vector<CrossValidationPart> parts;  // one per held-out run or half run
  SpeedComparison comparison;              // the parts pooled
};

struct CrossValidation {
  std::string method;                // "2-fold over steps" | "held-out logs"
  std::vector<double> split_time_s;  // 2-fold: where each run was split (from its first row)
  std::vector<CrossValidationFold> folds;
  SpeedComparison pooled;  // every fold's parts pooled (core/validation.hpp pool)
  std::vector<std::string> warnings;
};

// Cross-validates the motor model on `runs` (all of one PWM frequency or
// not: the fit takes every run's own). boram::Error naming the run when the
// runs cannot be split (no braked rest to split at: a single step, or a
// validation run without full rests) or when a fold's fit is refused.
CrossValidation cross_validate(const std::vector<MotorRun>& runs, const WheelMechanics& mech,
                               const CrossValidationOptions& options = {});

}  // namespace boram::workflow
