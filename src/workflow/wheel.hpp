// Which wheel of a log an analysis reads: the one rule every command and the
// report share (docs/architecture.md).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "formats/log.hpp"

namespace boram::workflow {

// The total path of a cumulative count series, in counts: the sum of
// |c[i] - c[i-1]|. A wheel that swings back and forth travels far even when
// it ends where it started; this is what "turned the most" measures.
std::int64_t travel_counts(const std::vector<std::int64_t>& counts);

// "left" or "right": `wheel` when given (boram::Error if it is neither, or
// the log lacks that wheel's encoder column; the message names --wheel),
// else the wheel with the longer travel_counts among the encoder columns the
// log has (left on a tie). boram::Error naming the log when it has no
// encoder column at all.
std::string choose_wheel(const Log& log, const std::optional<std::string>& wheel);

// The chosen wheel's counts.
const std::vector<std::int64_t>& wheel_counts(const Log& log, const std::string& wheel);

}  // namespace boram::workflow
