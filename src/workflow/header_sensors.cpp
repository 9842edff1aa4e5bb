#include "workflow/header_sensors.hpp"

#include <fmt/format.h>

namespace boram::workflow {

HeaderSensors header_sensors(const ParamSet& params, std::vector<std::string>& warnings) {
  HeaderSensors s;
  const std::optional<double> cpr = params.optional_number("sensors.encoder_cpr");
  if (!cpr) {
    warnings.push_back(fmt::format(
        "{}: sensors.encoder_cpr is not given: the header gets the paper's {} counts per wheel "
        "revolution (x4 decoding of its 32-line disk); set it to your encoder's (the fits write "
        "the logs' encoder_cpr into identified.toml), or the firmware measures the wheel wrong",
        params.files(), kPaperEncoderCpr));
    return s;
  }
  // The reader has checked it: a whole number of counts, 1 to 1e6 (core/plausible).
  s.encoder_cpr = static_cast<int>(*cpr);
  s.encoder_cpr_from_files = true;
  return s;
}

std::optional<int> logs_encoder_cpr(const std::vector<Log>& logs,
                                    std::vector<std::string>& warnings) {
  if (logs.empty()) return std::nullopt;
  for (const Log& log : logs) {
    if (log.encoder_cpr != logs.front().encoder_cpr) {
      warnings.push_back(
          fmt::format("{} has encoder_cpr = {} and {} has {}: one robot's logs must agree, so "
                      "sensors.encoder_cpr is not written (set it by hand)",
                      logs.front().path, logs.front().encoder_cpr, log.path, log.encoder_cpr));
      return std::nullopt;
    }
  }
  return logs.front().encoder_cpr;
}

std::vector<std::string> record_encoder_cpr(IdentifiedUpdate& update,
                                            const std::vector<Log>& logs) {
  std::vector<std::string> warnings;
  if (const std::optional<int> cpr = logs_encoder_cpr(logs, warnings)) {
    update.integers.push_back({"sensors.encoder_cpr", *cpr});
  }
  return warnings;
}

}  // namespace boram::workflow
