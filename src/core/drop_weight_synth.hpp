// The ideal closed-form drop-weight run (the seed paper's section 6.1), for
// tests and benchmarks: a weight on a string wound round the wheel's rim is
// let go, accelerates the wheel with constant a1 until the string leaves the
// rim, then Coulomb friction decelerates it with constant a2 until it stops.
// The motion is piecewise constant acceleration, so the angle is exact at
// every sample; the only error is the encoder's quantisation. Pure
// computation: no files.
#pragma once

#include <cstdint>
#include <vector>

#include "core/drop_weight.hpp"
#include "core/plant.hpp"

namespace boram {

struct DropWeightTruth {
  double inertia_kgm2 = 0.00053;                     // J
  double friction_torque_Nm = 0.0019;                // tau_f
  double load_mass_kg = kPaperRigLoadMass_kg;        // m_w
  double pulley_radius_m = kPaperRigPulleyRadius_m;  // r_p
  double gravity_m_s2 = 9.81;                        // g
  double drop_m = 0.5;                               // string unwound when it leaves the rim
  double release_time_s = 0.5;                       // when the weight is let go
  double rest_after_stop_s = 1.0;                    // logging goes on this long after the stop
  double sample_rate_hz = 500;
  int encoder_cpr = 128;       // counts per wheel revolution
  double encoder_phase = 0.3;  // [0, 1): where in a count the wheel rests at first
  int direction = +1;          // +1: counts increase as the weight falls
  // Misplaced encoder edges, in counts, repeating with the list's length (a
  // quadrature encoder decoded 4x: four edges per line, unevenly spaced).
  // Empty: ideal, evenly spaced edges. Each entry must lie in (-0.5, 0.5).
  std::vector<double> edge_error_counts;
};

// The closed form of the motion.
struct DropWeightMotion {
  double accel_rad_s2;       // a1 = (m_w g r_p - tau_f) / (J + m_w r_p^2), eqs. 23-24
  double decel_rad_s2;       // a2 = -tau_f / J, eq. 25
  double tau_g_Nm;           // m_w r_p (g - r_p a1), eq. 24
  double detach_time_s;      // when the angle reaches drop_m / r_p
  double detach_rate_rad_s;  // a1 (t_d - t_0)
  double stop_time_s;        // t_d - rate / a2
  double duration_s;         // the log's length
};
DropWeightMotion ideal_drop_weight_motion(const DropWeightTruth& truth);

// The wheel angle at time t, in the direction of motion (non-negative), rad.
double ideal_drop_weight_angle(const DropWeightMotion& motion, double release_time_s, double t_s);

// Samples at t_i = i / sample_rate_hz from 0 to duration_s, counts
// floor(encoder_phase + direction * angle / q) with q = 2 pi / encoder_cpr:
// a quadrature counter whose edges sit at fixed angles.
struct SyntheticEncoder {
  std::vector<double> t_s;
  std::vector<std::int64_t> counts;
};
SyntheticEncoder ideal_drop_weight_encoder(const DropWeightTruth& truth);

// The same run on the simulated plant (core/plant.hpp): the drop-weight
// apparatus on `apparatus.wheel`, the motor driven by `drive` throughout
// (DriveInput::disconnected(): leads unplugged; DriveInput::coasting(): leads
// on an idle driver, whose clamp diodes brake the wheel once K w exceeds
// supply_V + 2 diode drops), the weight let go at release_s, the encoder
// sampled at sample_rate_hz until duration_s. Viscous friction comes from
// sim.drive.viscous_friction_Nm_s_per_rad.
SyntheticEncoder plant_drop_weight_encoder(const RobotParams& robot, const SimulationParams& sim,
                                           const Apparatus& apparatus, const DriveInput& drive,
                                           double release_s, double duration_s,
                                           double sample_rate_hz);

}  // namespace boram
