// What `boram synth` writes: the log (docs/formats.md) and the truth
// file beside it (LOG.truth.toml, format "boram-truth/1", docs/simulation.md).
#pragma once

#include <string>

#include "core/synth.hpp"
#include "formats/log.hpp"

namespace boram {

struct SynthSource {
  std::string experiment_file;
  std::string plant_files;
};

// The log of a synthetic run, with the experiment's set-up in its metadata.
Log synth_log(const SynthRun& run, const ExperimentSpec& spec, const RobotParams& robot,
              const SimulationParams& sim, const SynthSource& source);

// The truth file: the plant's true parameters, the simulation's options and
// the run's phase times.
std::string synth_truth_toml(const SynthRun& run, const ExperimentSpec& spec,
                             const RobotParams& robot, const SimulationParams& sim,
                             const SynthSource& source);

// "LOG.csv" -> "LOG.truth.toml" (any extension replaced).
std::string truth_path_for(const std::string& log_path);

}  // namespace boram
