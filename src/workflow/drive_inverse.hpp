// The drive's inverse that `boram gains` writes into the firmware's header and
// `boram simulate` applies: from the parameter files' [drive_model]
// (workflow::wheel_model), or the paper's ideal drive without the table.
#pragma once

#include <array>

#include "core/plant.hpp"
#include "formats/gains_header.hpp"
#include "formats/params.hpp"

namespace boram::workflow {

// The drive of `params` and its inverse at the supply the firmware assumes
// (controller_supply_V: drive.supply_min_V, or its default share). Throws
// boram::Error naming the file and key when the drive delivers no voltage.
// With [drive_model.left] and [drive_model.right], each wheel's own law
// (HeaderDrive::per_wheel).
HeaderDrive header_drive(const ParamSet& params);

// Those wheels' K, R and drops, for the simulated plant (core/plant.hpp
// WheelDifference); all unset without them.
std::array<WheelDifference, 2> identified_wheel_differences(const ParamSet& params);

}  // namespace boram::workflow
