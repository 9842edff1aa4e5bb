// The exception types for expected failures. Error: bad input files, bad
// values, fits that did not converge, models that cannot be controlled, a
// port or board that fails; the command line prints what() after "error: "
// and exits 1. UsageError: the command line itself is wrong (a flag's value
// out of range, an output path that names an input); "error: " and exit 2.
// Programmer errors assert.
//
// An Error has a kind, which callers branch on (a guided session offers the
// capture again after a fit that failed, the port again after a device
// fault, and stops at bad input), and its message is built once: code that
// knows more of where it happened adds that as context (`within`, `noted`),
// which keeps the kind and the first message (`cause`).
#pragma once

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace boram {

enum class ErrorKind {
  kBadInput,   // a file, value, log or model that cannot be used as it is
  kFitFailed,  // the data were read, but a fit did not converge or is degenerate
  kDevice,     // the serial port, the board, avrdude or the simulated rig
};

// "bad input", "fit failed", "device".
inline const char* error_kind_name(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kBadInput:
      return "bad input";
    case ErrorKind::kFitFailed:
      return "fit failed";
    case ErrorKind::kDevice:
      return "device";
  }
  return "bad input";
}

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message, ErrorKind kind = ErrorKind::kBadInput)
      : std::runtime_error(message), kind_(kind), cause_(message) {}

  ErrorKind kind() const noexcept { return kind_; }
  // The message as it was first thrown, before any context.
  const std::string& cause() const noexcept { return cause_; }
  // The context added since, outermost first ("run.csv", "right wheel").
  const std::vector<std::string>& context() const noexcept { return context_; }

  // The same error (kind, cause) with `where` before it: what() becomes
  // "where: " followed by what() so far.
  Error within(const std::string& where) const {
    Error e(where + ": " + what(), kind_, cause_, context_);
    e.context_.insert(e.context_.begin(), where);
    return e;
  }
  // The same error with `note` after it: what() so far followed by `note`
  // (which brings its own separator, " (J and tau_f from robot.toml)").
  Error noted(const std::string& note) const {
    return Error(what() + note, kind_, cause_, context_);
  }

 private:
  Error(const std::string& message, ErrorKind kind, std::string cause,
        std::vector<std::string> context)
      : std::runtime_error(message),
        kind_(kind),
        cause_(std::move(cause)),
        context_(std::move(context)) {}
  ErrorKind kind_;
  std::string cause_;
  std::vector<std::string> context_;
};

// Not derived from Error on purpose: code that catches Error to add a file
// name to it must not turn a usage error into a bad-input one.
class UsageError : public std::runtime_error {
 public:
  explicit UsageError(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace boram
