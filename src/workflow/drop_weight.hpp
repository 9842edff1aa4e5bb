// The drop-weight analysis as `boram fit drop-weight` and `boram report` run
// it: the log's wheel (workflow/wheel.hpp), the set-up from flags or
// metadata, and the fit of eqs. 23-25 (core/drop_weight.hpp); also the
// drop-weight runs of `boram fit joint`. The command's defaults live here,
// once: the flags bind to DropWeightRequest's, and the command line written
// into the provenance compares against them.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/drop_weight.hpp"
#include "core/torque_speed.hpp"
#include "formats/log.hpp"

namespace boram::workflow {

// What the user asked for (the flags of `boram fit drop-weight`).
struct DropWeightRequest {
  std::optional<std::string> wheel;       // --wheel (default: the one that turned most)
  std::optional<double> mass_kg;          // --mass-kg (default: load_mass_kg metadata)
  std::optional<double> pulley_radius_m;  // --pulley-radius-m (default: pulley_radius_m)
  double gravity_m_s2 = DropWeightSetup{}.gravity_m_s2;                // --gravity-m-s2
  double edge_jitter_counts = DropWeightOptions{}.edge_jitter_counts;  // --edge-jitter-counts
  // The command's flags for the values above (the command sets these; empty
  // when it has no such flag): the messages about a value name its flag.
  struct Flags {
    std::string mass_kg, pulley_radius_m, gravity_m_s2, edge_jitter_counts;
  } flags;
};

// m_w and r_p from the request, else from the log's metadata; g from the
// request. boram::Error naming the flag (or the value, when the command has
// no flag for it), or the log and the metadata key, when a value is missing
// or not positive and finite, or when the edge jitter is outside [0, 0.5).
DropWeightSetup drop_weight_setup(const Log& log, const DropWeightRequest& request);

// The fit's options for the request: the quantiser-likelihood stage with the
// request's edge jitter, or least squares alone when it is 0.
DropWeightOptions drop_weight_options(const DropWeightRequest& request);

struct DropWeightAnalysis {
  std::string wheel;  // "left" or "right"
  EncoderTrace trace;
  DropWeightSetup setup;
  DropWeightFit fit;
  std::vector<std::string> warnings;  // the fit's, each prefixed with the log's path
};

// The whole analysis of one drop-weight log. boram::Error (prefixed with the
// log and the wheel when the fit refuses) as drop_weight_setup and
// fit_drop_weight throw it. It does not check the log's experiment: the
// command warns and goes on, the report only passes drop-weight logs.
DropWeightAnalysis analyse_drop_weight(const Log& log, const DropWeightRequest& request);

// The drop-weight run of one wheel for the joint fit (core/torque_speed.hpp),
// with m_w and r_p resolved as drop_weight_setup does. boram::Error when the
// log is not a drop-weight log.
DropWeightRun drop_weight_run(const Log& log, const std::string& wheel,
                              const DropWeightRequest& request);

}  // namespace boram::workflow
