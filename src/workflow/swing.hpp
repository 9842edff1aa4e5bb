// The swing analysis as `boram fit swing` and `boram report` run it: each
// log's columns in SI units (core/swing.hpp's SwingRun), the robot's mass,
// drives and gravity from the parameter files, and the fit.
#pragma once

#include <string>
#include <vector>

#include "core/swing.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"

namespace boram::workflow {

// One swing log in SI units: both encoders (-count 2 pi / cpr), the gyro
// (10-bit counts about the nominal 2.5 V zero, docs/kalman.md) and the added
// mass. boram::Error naming the log when its experiment is not swing, and
// naming the log and key when added_mass_kg or added_mass_distance_m is
// missing or negative.
SwingRun swing_run(const Log& log);

// M, J_d = 2 (J - m r^2 / 2) with its deviation from motor.inertia_kgm2_stddev,
// g, and l when the files hold body.cg_distance_m. boram::Error naming a
// missing key.
SwingBody swing_body(const ParamSet& params);

struct SwingAnalysis {
  SwingFit fit;
  SwingPeriodEstimate period;  // the stopwatch method, for comparison
  std::vector<std::string> warnings;
};

// The whole analysis. With two or more set-ups among the logs, l is
// identified and the files' body.cg_distance_m is not used.
SwingAnalysis analyse_swing(const std::vector<Log>& logs, const ParamSet& params);

}  // namespace boram::workflow
