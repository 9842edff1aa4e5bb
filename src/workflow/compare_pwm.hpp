// The PWM-frequency comparison (the paper's section 6.2 and Table 3, from
// data) as `boram compare-pwm` and `boram report` run it: the curves grouped
// by PWM frequency, each group's reference curve and relative slope spread
// (an ideal motor's slopes are all -K^2/R), each group's motor-and-drive
// model cross-validated (workflow/cross_validation.hpp), and the recommended
// frequency: the one whose model predicts its held-out data best, or, when a
// frequency cannot be cross-validated, the smallest slope spread.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "core/torque_speed.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "present/figures.hpp"
#include "workflow/cross_validation.hpp"

namespace boram::workflow {

struct PwmFrequency {
  double pwm_hz = 0;
  std::vector<TorqueSpeedCurve> curves;  // in the order given
  std::size_t reference = 0;             // reference_curve(curves): the smallest |slope|
  double slope_spread = 0;               // slope_spread(curves); NaN with fewer than two curves
  // Its steps inside the dead band (the wheel did not turn): evidence of the
  // drive's torque (at most tau_f there), not curves; in no spread or
  // reference.
  std::vector<DeadBandStep> dead_band_steps;
  // The motor model's cross-validation at this frequency (validate_pwm),
  // or why there is none.
  std::optional<CrossValidation> validation;
  std::string validation_refused;
};

struct PwmComparison {
  std::vector<PwmFrequency> frequencies;  // ascending frequency (grouped to the nearest Hz)
  // The frequency with the smallest slope spread among those with at least
  // two curves; nullopt when none has two. After validate_pwm: the one whose
  // model predicts its held-out data best, when every frequency has a
  // cross-validation.
  std::optional<std::size_t> recommended;
  std::optional<std::size_t> smallest_spread;  // the spread rule's choice
  std::string recommended_by =
      "slope_spread";                 // or "validated_fit", "validated_fit_tie_slope_spread"
  std::vector<std::string> warnings;  // why the spread rule, when it is used
};

// boram::Error naming the curve's source when a curve's pwm_hz is unknown
// (not positive), or when `curves` is empty. `dead_band_steps` go to their
// frequency's group as they are.
PwmComparison compare_pwm(const std::vector<TorqueSpeedCurve>& curves,
                          const std::vector<DeadBandStep>& dead_band_steps = {});

// What the cross-validation of each frequency reads: the torque-speed logs
// the curves came from (each split over its steps) and any validation logs
// (held out whole, at their own PWM frequency).
struct PwmValidationRequest {
  std::optional<std::string> wheel;  // default: the wheel that turned most (workflow/wheel.hpp)
  WheelMechanics mech;               // J, tau_f and b
  std::vector<DriveStructure> structures = MotorModelOptions{}.structures;
};

// Validated fits closer than this [percentage points] are a tie.
inline constexpr double kValidatedFitTie_percent = 2.0;

// Cross-validates the motor model of each frequency of `cmp` (compare_pwm's)
// and recommends by the validated fit: the largest pooled fit % of wheel
// speed, when every frequency could be validated (fits within
// kValidatedFitTie_percent of the best are tied, and the smallest slope
// spread among them decides: recommended_by "validated_fit_tie_slope_spread"); else by the slope
// spread, with a warning naming the frequency and why (a single step, no rest to split at, the fit
// refused). Validation logs at a frequency with no torque-speed log are named in a warning and not
// used.
void validate_pwm(PwmComparison& cmp, const std::vector<Log>& torque_speed_logs,
                  const std::vector<Log>& validation_logs, const ParamSet* params,
                  const PwmValidationRequest& request);

// True when every curve's pwm_hz is known and there are at least two
// frequencies: what the report needs to show the comparison.
bool several_pwm_frequencies(const std::vector<TorqueSpeedCurve>& curves);

// The reference curve the comparison stands behind, as an index into
// `curves` (the curves compare_pwm was given): the recommended frequency's
// reference (the K and R `boram compare-pwm` prints), else reference_curve
// over them all.
std::size_t recommended_reference(const PwmComparison& comparison,
                                  const std::vector<TorqueSpeedCurve>& curves);

// The comparison as the figure draws it (present/figures.hpp).
std::vector<figures::PwmGroup> figure_groups(const PwmComparison& comparison);

}  // namespace boram::workflow
