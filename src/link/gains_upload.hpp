// `boram gains --upload --port PATH`: the designed gains sent to the running
// balancing firmware in one checked frame (docs/balancing.md, "Loading gains
// without reflashing"). The firmware stores them in EEPROM with a layout
// version and a CRC and uses them from its next boot; it refuses gains for
// another sample period or unusable values.
#pragma once

#include <string>

#include "core/firmware_gains.hpp"
#include "link/serial_port.hpp"
#include "onboard/boram_balance.h"

namespace boram {

struct GainsUploadResult {
  std::string firmware;  // the firmware's hello: "boram-balance 1 (atmega168, 16000000 Hz)"
};

// Checks that the link answers as the balancing firmware, sends the record
// and waits for the firmware's answer. Throws boram::Error naming the link
// when it is silent for `timeout_s`, is another firmware, or refuses the
// gains (and why).
GainsUploadResult upload_gains(ByteLink& link, const bb_gains& gains, double timeout_s = 3.0);

}  // namespace boram
