#include "workflow/header_sensors.hpp"

#include <fmt/format.h>

#include "core/error.hpp"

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
  } else {
    // The reader has checked it: a whole number of counts, 1 to 1e6 (core/plausible).
    s.encoder_cpr = static_cast<int>(*cpr);
    s.encoder_cpr_from_files = true;
  }
  // The IMU: the readers have checked the ranges (core/plausible).
  std::vector<std::string> imu_missing;
  auto imu = [&](const char* key, double& value) {
    if (auto v = params.optional_number(std::string("sensors.") + key)) {
      value = *v;
    } else {
      imu_missing.push_back(std::string("sensors.") + key);
    }
  };
  imu("accel_sensitivity_V_per_g", s.accel_sensitivity_V_per_g);
  imu("accel_zero_V", s.accel_zero_V);
  imu("gyro_sensitivity_V_per_deg_s", s.gyro_sensitivity_V_per_deg_s);
  imu("gyro_null_V", s.gyro_null_V);
  if (!imu_missing.empty()) {
    warnings.push_back(fmt::format(
        "{}: {} not given: the header gets the paper's IMU (ADXL203 1 V/g at 2.5 V, ADXRS300 "
        "5 mV/(deg/s) at 2.5 V); set them from your sensors' data sheets, or the firmware "
        "reads the tilt and its rate wrong",
        params.files(), fmt::join(imu_missing, ", ")));
  }
  std::vector<std::string> polarity_missing;
  for (std::size_t m = 0; m < 2; ++m) {
    const std::string key = fmt::format("sensors.motor_{}_polarity", m == 0 ? "left" : "right");
    if (auto v = params.optional_number(key)) {
      if (*v != 1 && *v != -1) {
        throw Error(
            fmt::format("{}: {} = {}: must be 1 (as the paper wired it) or -1 (the "
                        "motor's leads the other way round against its encoder)",
                        params.files(), key, *v));
      }
      s.motor_polarity[m] = static_cast<int>(*v);
    } else {
      polarity_missing.push_back(key);
    }
  }
  if (!polarity_missing.empty()) {
    warnings.push_back(fmt::format(
        "{}: {} not given: the header takes each motor as the paper wired it (polarity 1: a "
        "positive duty turns the wheel the way its encoder counts up); a motor wired the other "
        "way round makes the loop push the robot over",
        params.files(),
        polarity_missing.size() == 2 ? polarity_missing[0] + " and " + polarity_missing[1]
                                     : polarity_missing[0]));
  }
  s.defaulted = imu_missing;
  s.defaulted.insert(s.defaulted.end(), polarity_missing.begin(), polarity_missing.end());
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
