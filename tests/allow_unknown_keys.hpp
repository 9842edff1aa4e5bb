// For tests of the readers' warnings: unknown keys allowed (as
// --allow-unknown-keys sets them) for the life of the object, refused again
// after it (the default, formats/toml_fields.hpp).
#pragma once

#include "formats/toml_fields.hpp"

namespace boram::testing {

class AllowUnknownKeys {
 public:
  AllowUnknownKeys() { set_unknown_keys_allowed(true); }
  ~AllowUnknownKeys() { set_unknown_keys_allowed(false); }
  AllowUnknownKeys(const AllowUnknownKeys&) = delete;
  AllowUnknownKeys& operator=(const AllowUnknownKeys&) = delete;
};

}  // namespace boram::testing
