#include "formats/setup_metadata.hpp"

#include <fmt/format.h>

#include <cmath>

#include "core/error.hpp"

namespace boram {
namespace {

bool differ(double a, double b) {
  return std::abs(a - b) > 1e-9 * std::max(std::abs(a), std::abs(b));
}

std::string with_unit(double v, std::string_view unit) {
  return unit.empty() ? fmt::format("{}", v) : fmt::format("{} {}", v, unit);
}

}  // namespace

std::optional<SetupValue> choose_setup_value(
    std::string_view key, std::string_view unit,
    const std::vector<std::optional<SetupValue>>& candidates, std::vector<std::string>& warnings) {
  std::optional<SetupValue> chosen;
  for (const std::optional<SetupValue>& c : candidates) {
    if (!c) continue;
    if (!chosen) {
      chosen = c;
      continue;
    }
    if (differ(c->value, chosen->value)) {
      warnings.push_back(
          fmt::format("{}: {} gives {}, but {} gives {}; the log records {} (from {})", key,
                      chosen->source, with_unit(chosen->value, unit), c->source,
                      with_unit(c->value, unit), with_unit(chosen->value, unit), chosen->source));
    }
  }
  return chosen;
}

std::optional<SetupValue> params_supply_V(const ParamSet& params) {
  auto v = params.optional_number("drive.supply_V");
  if (!v) return std::nullopt;
  return SetupValue{*v, params.where("drive.supply_V") + " (drive.supply_V)"};
}

std::optional<SetupValue> params_encoder_cpr(const ParamSet& params) {
  auto v = params.optional_number("sensors.encoder_cpr");
  if (!v) return std::nullopt;
  if (*v != std::floor(*v) || *v > 1e9) {
    throw Error(fmt::format("{}: key 'sensors.encoder_cpr' = {}: must be a whole number",
                            params.where("sensors.encoder_cpr"), *v));
  }
  return SetupValue{*v, params.where("sensors.encoder_cpr") + " (sensors.encoder_cpr)"};
}

std::vector<std::string> log_setup_disagreements(const Log& log, const ParamSet* params,
                                                 bool uses_supply) {
  std::vector<std::string> out;
  if (params == nullptr) return out;
  if (uses_supply) {
    auto logged = log.meta_number("supply_V");
    auto file = params_supply_V(*params);
    if (logged && file && differ(*logged, file->value)) {
      out.push_back(fmt::format(
          "{}: the log's supply_V = {} V disagrees with drive.supply_V = {} V ({}); using the "
          "log's {} V, which records the run",
          log.path, *logged, file->value, params->where("drive.supply_V"), *logged));
    }
  }
  auto cpr = params_encoder_cpr(*params);
  if (cpr && differ(static_cast<double>(log.encoder_cpr), cpr->value)) {
    out.push_back(fmt::format(
        "{}: the log's encoder_cpr = {} disagrees with sensors.encoder_cpr = {} ({}); using the "
        "log's {}, which records the run",
        log.path, log.encoder_cpr, cpr->value, params->where("sensors.encoder_cpr"),
        log.encoder_cpr));
  }
  return out;
}

void refuse_mixed_setup(const std::vector<const Log*>& logs, bool one_drive) {
  struct Key {
    std::string_view name, unit;
    bool drive;
  };
  for (const Key& key :
       {Key{"supply_V", "V", false}, Key{"encoder_cpr", "", false}, Key{"pwm_hz", "Hz", true}}) {
    if (key.drive && !one_drive) continue;
    const Log* first = nullptr;
    double first_value = 0;
    for (const Log* each : logs) {
      const Log& log = *each;
      const std::optional<double> v = key.name == "encoder_cpr"
                                          ? std::optional<double>(log.encoder_cpr)
                                          : log.meta_number(key.name);
      if (!v) continue;
      if (first == nullptr) {
        first = &log;
        first_value = *v;
        continue;
      }
      if (!differ(*v, first_value)) continue;
      const std::string why =
          key.drive ? "each PWM frequency is its own drive (its dead band and losses differ): "
                      "fit one frequency at a time (boram compare-pwm compares them)"
                    : "logs of different robots or set-ups cannot be fitted together: give each "
                      "robot's logs on their own";
      throw Error(fmt::format("{}: {} = {}, but {}: {} = {}: {}", log.meta_where(key.name),
                              key.name, with_unit(*v, key.unit), first->meta_where(key.name),
                              key.name, with_unit(first_value, key.unit), why));
    }
  }
}

}  // namespace boram
