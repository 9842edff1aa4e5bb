#include "workflow/back_emf.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace boram::workflow {
namespace {

double gain_value(const Log& log, const std::optional<double>& flag) {
  double g = 0;
  if (flag) {
    g = *flag;
    if (!(std::isfinite(g) && g > 0 && g < 1)) {
      throw Error(fmt::format("--divider-gain {}: must be in (0, 1) (R2 / (R1 + R2))", g));
    }
    return g;
  }
  const std::optional<double> m = log.meta_number("emf_divider_gain");
  if (!m) {
    throw Error(fmt::format(
        "{}: missing metadata key 'emf_divider_gain' (a '# emf_divider_gain = ...' line) and "
        "no --divider-gain given",
        log.path));
  }
  if (!(*m > 0 && *m < 1)) {
    throw Error(
        fmt::format("{}: metadata 'emf_divider_gain' = {} must be in (0, 1)", log.path, *m));
  }
  return *m;
}

}  // namespace

// --wheel, else the log's emf_wheel, else the one wheel that turned.
std::string back_emf_wheel(const Log& log, const std::string& wanted) {
  std::string w = wanted;
  if (w.empty()) {
    if (auto m = log.meta("emf_wheel")) {
      if (*m != "left" && *m != "right") {
        throw Error(
            fmt::format("{}: metadata 'emf_wheel' = '{}' must be left or right", log.path, *m));
      }
      w = *m;
    }
  }
  if (w.empty()) {
    auto moved = [](const std::vector<std::int64_t>& c) {
      return !c.empty() &&
             *std::max_element(c.begin(), c.end()) != *std::min_element(c.begin(), c.end());
    };
    const bool l = moved(log.enc_left), r = moved(log.enc_right);
    if (l == r) {
      throw Error(fmt::format("{}: no metadata 'emf_wheel' and {} wheel turned: give --wheel",
                              log.path, l ? "each" : "no"));
    }
    w = l ? "left" : "right";
  }
  const auto& counts = w == "left" ? log.enc_left : log.enc_right;
  if (counts.empty()) throw Error(fmt::format("{}: no enc_{} column", log.path, w));
  return w;
}

BackEmfAnalysis analyse_back_emf(const Log& log, const BackEmfRequest& request) {
  if (log.emf_adc.empty()) {
    throw Error(fmt::format(
        "{}: no emf_adc column (a drop-weight run captured with emf_divider_gain in its "
        "experiment file; docs/drop-weight.md)",
        log.path));
  }
  const std::string wheel = back_emf_wheel(log, request.wheel);
  BackEmfData data;
  data.t_s = log.t_s;
  data.counts = wheel == "left" ? log.enc_left : log.enc_right;
  data.adc = log.emf_adc;
  data.encoder_cpr = log.encoder_cpr;
  data.divider_gain = gain_value(log, request.divider_gain);
  data.adc_reference_V = 5;
  if (auto v = log.meta_number("adc_reference_V")) {
    if (!(*v > 0)) {
      throw Error(
          fmt::format("{}: metadata 'adc_reference_V' = {} must be positive", log.path, *v));
    }
    data.adc_reference_V = *v;
  }
  std::vector<std::string> warnings;
  if (request.divider_gain_stddev) {
    if (!(std::isfinite(*request.divider_gain_stddev) && *request.divider_gain_stddev >= 0)) {
      throw Error(
          fmt::format("--divider-gain-stddev {}: must be >= 0", *request.divider_gain_stddev));
    }
    data.divider_gain_stddev = *request.divider_gain_stddev;
  } else {
    warnings.push_back(
        "no --divider-gain-stddev: K's standard deviation leaves out the divider gain's own "
        "tolerance (1 % resistors: about 1.3 % of g)");
  }
  BackEmfFit fit;
  try {
    fit = fit_back_emf(data);
  } catch (const Error& e) {
    throw e.within(fmt::format("{}: {} wheel", log.path, wheel));
  }
  for (const std::string& w : fit.warnings) warnings.push_back(log.path + ": " + w);
  BackEmfAnalysis a;
  a.wheel = wheel;
  a.data = std::move(data);
  a.fit = std::move(fit);
  a.warnings = std::move(warnings);
  return a;
}

}  // namespace boram::workflow
