// The exception types for expected failures. Error: bad input files, bad
// values, fits that did not converge, models that cannot be controlled; the
// command line prints what() after "error: " and exits 1. UsageError: the
// command line itself is wrong (a flag's value out of range, an output path
// that names an input); "error: " and exit 2. Programmer errors assert.
#pragma once

#include <stdexcept>
#include <string>

namespace boram {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Not derived from Error on purpose: code that catches Error to add a file
// name to it must not turn a usage error into a bad-input one.
class UsageError : public std::runtime_error {
 public:
  explicit UsageError(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace boram
