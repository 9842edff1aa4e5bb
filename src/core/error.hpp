// The one exception type for expected failures: bad input files, bad values,
// fits that did not converge, models that cannot be controlled. The command
// line prints what() after "error: " and exits 1. Programmer errors assert.
#pragma once

#include <stdexcept>
#include <string>

namespace boram {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace boram
