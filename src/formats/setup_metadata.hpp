// The set-up a log records about its run that the encoder and the duty cannot
// tell: the motor supply (`supply_V`) and the encoder's counts per wheel
// revolution (`encoder_cpr`). `boram capture` takes them from its flags, the
// experiment file or the parameter files and never guesses them; the fits
// compare a log's values with the parameter files (docs/firmware.md,
// docs/formats.md).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "formats/log.hpp"
#include "formats/params.hpp"

namespace boram {

// One value of the set-up and where it came from, for messages.
struct SetupValue {
  double value = 0;
  std::string source;  // "--supply-v", "drop.toml:7", "robot.toml:22 (drive.supply_V)"
};

// The first candidate that holds a value (callers order them: the flag, the
// experiment file, the parameter files). Each later candidate whose value
// differs adds a warning to `warnings` naming `key`, both values (with `unit`)
// and where each came from, and which one is used.
std::optional<SetupValue> choose_setup_value(
    std::string_view key, std::string_view unit,
    const std::vector<std::optional<SetupValue>>& candidates, std::vector<std::string>& warnings);

// drive.supply_V of the parameter files, if there is one.
std::optional<SetupValue> params_supply_V(const ParamSet& params);
// sensors.encoder_cpr of the parameter files, if there is one; boram::Error
// naming the file and line when it is not a whole number.
std::optional<SetupValue> params_encoder_cpr(const ParamSet& params);

// One warning for each of the log's set-up values that disagrees with the
// parameter files: `supply_V` against drive.supply_V (when `uses_supply`:
// the torque-speed fits), `encoder_cpr` against sensors.encoder_cpr. The log's
// value is the one used, since it records the run; the warning says so.
std::vector<std::string> log_setup_disagreements(const Log& log, const ParamSet* params,
                                                 bool uses_supply);

// Logs given together to one fit or report must be of one robot: throws
// boram::Error when two of them record a different `supply_V` or
// `encoder_cpr`, naming both files, lines and values (a log without the key
// is not compared). With `one_drive` (`fit motor`: one drive model for all
// its logs), `pwm_hz` too: each PWM frequency is its own drive. The first
// disagreement is named, in that order of keys, against the first log that
// holds the key.
void refuse_mixed_setup(const std::vector<const Log*>& logs, bool one_drive);

}  // namespace boram
