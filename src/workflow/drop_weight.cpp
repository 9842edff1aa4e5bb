#include "workflow/drop_weight.hpp"

#include <fmt/format.h>

#include <cmath>

#include "core/error.hpp"
#include "core/plausible.hpp"
#include "workflow/wheel.hpp"

namespace boram::workflow {
namespace {

// "FLAG VALUE" when the command has the flag, else "NAME = VALUE".
std::string given(const std::string& flag, const char* name, double value) {
  return flag.empty() ? fmt::format("{} = {}", name, value) : fmt::format("{} {}", flag, value);
}

double setup_value(const Log& log, const std::optional<double>& flag, const char* key,
                   const std::string& flag_name, const char* quantity) {
  if (flag) {
    if (!(std::isfinite(*flag) && *flag > 0)) {
      throw UsageError(fmt::format("{}: must be positive", given(flag_name, key, *flag)));
    }
    if (auto why = implausible(quantity, *flag)) {
      throw UsageError(fmt::format("{}: {}", given(flag_name, key, *flag), *why));
    }
    return *flag;
  }
  std::optional<double> meta = log.meta_number(key);
  if (!meta) {
    throw Error(fmt::format("{}: missing metadata key '{}' (a '# {} = ...' line){}", log.path, key,
                            key, flag_name.empty() ? "" : " and no " + flag_name + " given"));
  }
  if (!(std::isfinite(*meta) && *meta > 0)) {
    throw Error(fmt::format("{}: metadata '{}' = {} must be positive", log.path, key, *meta));
  }
  if (auto why = implausible(quantity, *meta)) {
    throw Error(fmt::format("{}: metadata '{}' = {}: {}", log.path, key, *meta, *why));
  }
  return *meta;
}

}  // namespace

DropWeightSetup drop_weight_setup(const Log& log, const DropWeightRequest& request) {
  DropWeightSetup setup;
  setup.load_mass_kg =
      setup_value(log, request.mass_kg, "load_mass_kg", request.flags.mass_kg, "load.mass_kg");
  setup.pulley_radius_m = setup_value(log, request.pulley_radius_m, "pulley_radius_m",
                                      request.flags.pulley_radius_m, "load.pulley_radius_m");
  if (!(std::isfinite(request.gravity_m_s2) && request.gravity_m_s2 > 0)) {
    throw Error(fmt::format("{}: must be positive", given(request.flags.gravity_m_s2,
                                                          "gravity_m_s2", request.gravity_m_s2)));
  }
  setup.gravity_m_s2 = request.gravity_m_s2;
  return setup;
}

DropWeightOptions drop_weight_options(const DropWeightRequest& request) {
  const double s = request.edge_jitter_counts;
  if (!(std::isfinite(s) && s >= 0 && s < 0.5)) {
    throw Error(fmt::format("{}: must be in [0, 0.5)",
                            given(request.flags.edge_jitter_counts, "edge_jitter_counts", s)));
  }
  DropWeightOptions options;
  options.cell_likelihood = s > 0;
  if (options.cell_likelihood) options.edge_jitter_counts = s;
  return options;
}

DropWeightAnalysis analyse_drop_weight(const Log& log, const DropWeightRequest& request) {
  // A log of another experiment is named as such (not by the first metadata
  // key it happens to lack).
  const std::pair<const char*, const char*> other_kinds[] = {
      {"torque-speed", "boram fit torque-speed"},
      {"validation", "boram validate"},
      {"imu", "boram kalman"}};
  for (const auto& [kind, command] : other_kinds) {
    if (log.experiment == kind) {
      throw Error(fmt::format("{}: experiment = {}, not a drop-weight log (its command is {})",
                              log.path, log.experiment, command));
    }
  }
  DropWeightAnalysis a;
  a.wheel = choose_wheel(log, request.wheel);
  a.setup = drop_weight_setup(log, request);
  const DropWeightOptions options = drop_weight_options(request);
  a.trace = EncoderTrace{log.t_s, wheel_counts(log, a.wheel), log.encoder_cpr};
  try {
    a.fit = fit_drop_weight(a.trace, a.setup, options);
  } catch (const Error& e) {
    // The wheel was chosen because the other one's column is missing: say so,
    // the true cause when the weight hung on that wheel.
    const std::string other = a.wheel == "left" ? "right" : "left";
    const std::string note =
        !request.wheel && wheel_counts(log, other).empty()
            ? fmt::format(
                  " (the log has no enc_{} column, so the {} wheel is the only one it "
                  "records; if the weight hung on the {} wheel, its encoder was not "
                  "logged)",
                  other, a.wheel, other)
            : std::string();
    throw e.within(fmt::format("{}: {} wheel", log.path, a.wheel)).noted(note);
  }
  for (const std::string& w : a.fit.warnings) a.warnings.push_back(log.path + ": " + w);
  return a;
}

DropWeightRun drop_weight_run(const Log& log, const std::string& wheel,
                              const DropWeightRequest& request) {
  if (log.experiment != "drop-weight") {
    throw Error(
        fmt::format("{}: experiment = {}, not a drop-weight log", log.path, log.experiment));
  }
  const DropWeightSetup setup = drop_weight_setup(log, request);
  DropWeightRun r;
  r.source = fmt::format("{} ({} wheel)", log.path, wheel);
  r.t_s = log.t_s;
  r.counts = wheel_counts(log, wheel);
  r.encoder_cpr = log.encoder_cpr;
  r.load_mass_kg = setup.load_mass_kg;
  r.pulley_radius_m = setup.pulley_radius_m;
  return r;
}

}  // namespace boram::workflow
