// `boram fit back-emf` as a step the CLI and the report share: the
// drop-weight log with its back-emf channel (emf_adc) made into the fit's
// data (wheel, divider gain, ADC reference from the flags or the log's
// metadata), and the fit (core/back_emf.hpp; docs/drop-weight.md,
// "Measuring K from the back-emf").
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/back_emf.hpp"
#include "formats/log.hpp"

namespace boram::workflow {

struct BackEmfRequest {
  std::string wheel;                          // "", "left" or "right" (--wheel)
  std::optional<double> divider_gain;         // --divider-gain, else the log's
  std::optional<double> divider_gain_stddev;  // --divider-gain-stddev
};

struct BackEmfAnalysis {
  std::string wheel;
  BackEmfData data;
  BackEmfFit fit;
  std::vector<std::string> warnings;  // for stderr, each naming what it is about
};

// The wheel on the divider: `wanted`, else the log's emf_wheel, else the one
// wheel that turned. Throws boram::Error naming the log otherwise.
std::string back_emf_wheel(const Log& log, const std::string& wanted);

// Throws boram::Error naming the log for a log without emf_adc, a divider
// gain or reference out of range, or a fit that fails.
BackEmfAnalysis analyse_back_emf(const Log& log, const BackEmfRequest& request);

}  // namespace boram::workflow
