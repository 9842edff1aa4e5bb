// Checks across experiments: one quantity that two runs measured, set side by
// side with their standard deviations, and what a disagreement most likely
// means physically and which run settles it. The report shows them
// ("Cross-checks"); docs/drop-weight.md, "Two masses", says what a pair of
// drop-weight masses can and cannot show.
#pragma once

#include <string>
#include <vector>

#include "core/drop_weight.hpp"

namespace boram {

// Two values disagree beyond this many standard deviations of their
// difference (the two runs' standard deviations in quadrature). Three, not
// two: a report makes several checks, and the fits' error bars cover their
// errors (docs/benchmarks.md, "Error bars that cover the error").
inline constexpr double kCrossCheckSigmas = 3;

struct CrossCheck {
  std::string quantity;               // "J" or "tau_f"
  std::string unit;                   // "kg m^2", "N m"
  std::string first_run, second_run;  // each a log and what sets it apart (its weight)
  double first = 0, first_stddev = 0, second = 0, second_stddev = 0;
  double difference_sigmas = 0;  // |second - first| / sqrt(sd1^2 + sd2^2)
  bool agrees = true;            // difference_sigmas <= kCrossCheckSigmas
  std::string message;  // one paragraph: the agreement, or the likely cause and what settles it
};

// One drop-weight run's fit, the weight it hung and the wheel it turned.
struct DropWeightRunFit {
  std::string log;
  double load_mass_kg = 0;
  DropWeightFit fit;
  std::string wheel;  // "left", "right" (or "" when not known)
};

// J and tau_f of every run against the first run on the same wheel (two
// wheels are two drives, compared by fit motor --wheel both, not here).
// Nothing in eqs. 23-25 depends on the weight, so runs of one wheel with any
// weights (or the same one) must agree; empty when no wheel has two runs.
std::vector<CrossCheck> drop_weight_mass_checks(const std::vector<DropWeightRunFit>& runs);

}  // namespace boram
