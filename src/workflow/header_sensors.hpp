// The sensors' constants `boram gains` writes into the firmware's header
// beside the gains, from the parameter files.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "formats/gains_header.hpp"
#include "formats/identified_params.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"

namespace boram::workflow {

// sensors.encoder_cpr (a whole number of counts per wheel revolution; the
// fits write the logs' into identified.toml), else the paper's 128 with a
// warning in `warnings` naming the key: a firmware that counts another
// encoder as 128 counts measures the wheel wrong, and the robot falls.
HeaderSensors header_sensors(const ParamSet& params, std::vector<std::string>& warnings);

// What a fit writes as sensors.encoder_cpr: its logs' encoder_cpr, when they
// agree; else nothing, with a warning naming two logs that disagree.
std::optional<int> logs_encoder_cpr(const std::vector<Log>& logs,
                                    std::vector<std::string>& warnings);
// Adds it to a fit's update of identified.toml; returns the warnings.
std::vector<std::string> record_encoder_cpr(IdentifiedUpdate& update, const std::vector<Log>& logs);

}  // namespace boram::workflow
