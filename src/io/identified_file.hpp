// Parameter files of identified values (../CONTRACT.md section 2): what the
// fits and `boram kalman` write, to be layered after the hand-measured robot
// (`boram gains robot.toml identified.toml`). Shared by every module that
// writes identified values.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace boram {

// One value, by its full key: "kalman.q_angle_rad2_per_s".
struct IdentifiedValue {
  std::string key;
  double value = 0;
};

// Writes `values` and `provenance` (keys below "provenance.", string values)
// into the boram-params/1 file at `path`. An existing file is updated: the
// given keys replace the same keys, every other key is kept (its comments are
// not). Throws boram::Error naming the file, and leaves it untouched, when the
// existing file is not a valid boram-params/1 file, a key's table is a value
// in it, or the file cannot be written (io/atomic_file.hpp).
void write_identified_values(const std::string& path, const std::vector<IdentifiedValue>& values,
                             const std::vector<std::pair<std::string, std::string>>& provenance);

}  // namespace boram
