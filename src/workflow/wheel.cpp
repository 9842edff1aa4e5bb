#include "workflow/wheel.hpp"

#include <fmt/format.h>

#include <cstdlib>

#include "core/error.hpp"

namespace boram::workflow {

std::int64_t travel_counts(const std::vector<std::int64_t>& counts) {
  std::int64_t sum = 0;
  for (std::size_t i = 1; i < counts.size(); ++i) sum += std::llabs(counts[i] - counts[i - 1]);
  return sum;
}

const std::vector<std::int64_t>& wheel_counts(const Log& log, const std::string& wheel) {
  return wheel == "left" ? log.enc_left : log.enc_right;
}

std::string choose_wheel(const Log& log, const std::optional<std::string>& wheel) {
  if (wheel) {
    if (*wheel != "left" && *wheel != "right") {
      throw Error(fmt::format("--wheel {}: expected left or right", *wheel));
    }
    if (wheel_counts(log, *wheel).empty()) {
      throw Error(fmt::format("{}: no enc_{} column (--wheel {})", log.path, *wheel, *wheel));
    }
    return *wheel;
  }
  if (log.enc_left.empty() && log.enc_right.empty()) {
    throw Error(fmt::format("{}: no encoder column (enc_left or enc_right)", log.path));
  }
  if (log.enc_right.empty()) return "left";
  if (log.enc_left.empty()) return "right";
  return travel_counts(log.enc_right) > travel_counts(log.enc_left) ? "right" : "left";
}

}  // namespace boram::workflow
