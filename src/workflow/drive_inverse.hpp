// The drive's inverse that `boram gains` writes into the firmware's header and
// `boram simulate` applies: from the parameter files' [drive_model]
// (workflow::wheel_model), or the paper's ideal drive without the table.
#pragma once

#include "io/gains_header.hpp"
#include "io/params.hpp"

namespace boram::workflow {

// The drive of `params` and its inverse at drive.supply_V. Throws
// boram::Error naming the file and key when the drive delivers no voltage.
HeaderDrive header_drive(const ParamSet& params);

}  // namespace boram::workflow
