#include "workflow/drive_inverse.hpp"

#include <fmt/format.h>

#include "core/error.hpp"
#include "workflow/motor_model.hpp"

namespace boram::workflow {

HeaderDrive header_drive(const ParamSet& params) {
  const double supply_V = params.number("drive.supply_V");
  const std::optional<std::string> structure = params.optional_string("drive_model.structure");
  if (!structure) return ideal_header_drive(supply_V);
  HeaderDrive d;
  d.structure = *structure;
  d.from_files = true;
  d.drive = wheel_model(params).drive;
  try {
    d.inverse = drive_inverse(d.drive, supply_V);
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", params.where("drive_model.driver_drop_V"), e.what()));
  }
  return d;
}

}  // namespace boram::workflow
