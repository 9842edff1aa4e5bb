// The ideal closed-form drop-weight run (core/drop_weight_synth.hpp) as a
// boram-log/1 log, for tests and benchmarks.
#pragma once

#include "core/drop_weight_synth.hpp"
#include "io/log.hpp"

namespace boram {

// The moving wheel is `enc_right` when right_wheel, `enc_left` otherwise; the
// other wheel's column is present and stays at zero. Metadata: encoder_cpr,
// sample_period_s, load_mass_kg, pulley_radius_m, and the truth
// (truth_inertia_kgm2, truth_friction_torque_Nm) for the record.
Log ideal_drop_weight_log(const DropWeightTruth& truth, bool right_wheel = false);

}  // namespace boram
