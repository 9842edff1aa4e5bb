// Drop-weight identification of the actuator assembly's inertia J and Coulomb
// friction tau_f (the seed paper's section 6.1, eqs. 23-25), from the encoder
// counts of one run. Pure computation: no files, no printing.
//
// Instead of the paper's differentiated velocity and one straight line per
// phase, one least-squares problem (Ceres) fits the encoder angle itself with
// the whole run's piecewise model
//   theta(t) = c                                    t < t0        (rest)
//            = c + a1 (t - t0)^2 / 2                t0 <= t < td  (accelerating)
//            = theta_d + w_d u + a2 u^2 / 2         td <= t < ts  (coasting, u = t - td)
//            = theta_s                              t >= ts       (stopped)
// with w_d = a1 (td - t0) and ts = td - w_d / a2, so that angle and rate are
// continuous at the release t0, at the detach td and at the stop ts. The
// unknowns are c, t0, td, a1 and a2. Angles are taken in the direction of
// motion (a wheel turning backwards is mirrored), so a1 > 0 > a2.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace boram {

// The apparatus: the hanging weight and the rim it is wound on.
struct DropWeightSetup {
  double load_mass_kg = 0;     // m_w
  double pulley_radius_m = 0;  // r_p
  double gravity_m_s2 = 9.81;  // g
};

// Eqs. 23-25: tau_g = m_w r_p (g - r_p a1), J = tau_g / (a1 - a2),
// tau_f = -J a2. Throws boram::Error naming the setup value that is not
// positive and finite.
struct DropWeightTorques {
  double tau_g_Nm = 0;
  double inertia_kgm2 = 0;        // J
  double friction_torque_Nm = 0;  // tau_f
};
DropWeightTorques drop_weight_torques(double accel_rad_s2, double decel_rad_s2,
                                      const DropWeightSetup& setup);
// d(tau_g, J, tau_f) / d(a1, a2): the Jacobian that carries the covariance of
// the accelerations to the torques and the inertia.
Eigen::Matrix<double, 3, 2> drop_weight_torques_jacobian(double accel_rad_s2, double decel_rad_s2,
                                                         const DropWeightSetup& setup);

// The piecewise model above; p = [c, t0, td, a1, a2]. With `gradient`
// non-null it receives d theta / d p (analytic; the fit itself uses automatic
// differentiation of the same model, and a test compares the two).
using DropWeightParams = Eigen::Matrix<double, 5, 1>;
double drop_weight_angle(double t_s, const DropWeightParams& p,
                         DropWeightParams* gradient = nullptr);

// The quantiser's likelihood for one sample (stage 2 of the fit): with
// e = theta_model - theta_measured, L(e) = Phi((q/2 - e)/s) - Phi((-q/2 - e)/s)
// is the probability of the reading when the encoder's edges are jittered by
// N(0, s^2); returns r = sqrt(-2 log L) and dr/de.
std::pair<double, double> drop_weight_cell_residual(double e, double q, double s);

// One wheel's encoder: sample times and cumulative counts.
struct EncoderTrace {
  std::vector<double> t_s;           // strictly increasing
  std::vector<std::int64_t> counts;  // cumulative signed counts
  int counts_per_rev = 0;            // encoder_cpr
};

// Phases found from the counts alone (the starting point of the fit).
struct DropWeightPhases {
  int direction = 1;           // +1 counts increase while the weight falls, -1 decrease
  double quantum_rad = 0;      // q = 2 pi / cpr
  std::size_t first_move = 0;  // first sample whose count differs from the first one
  std::size_t last_move = 0;   // last sample whose count differs from the one before
  double release_time_s = 0;   // estimates
  double detach_time_s = 0;
  double stop_time_s = 0;
  double peak_rate_rad_s = 0;
  double accel_rad_s2 = 0;
  double decel_rad_s2 = 0;
  double initial_angle_rad = 0;
};
// Throws boram::Error when the wheel never moved, when no detach is found
// (the rate still rising at the end of the motion) or when a phase has too
// few samples.
DropWeightPhases detect_drop_weight_phases(const EncoderTrace& trace,
                                           std::size_t min_phase_samples = 10);

struct DropWeightOptions {
  std::size_t min_phase_samples = 10;  // accelerating and coasting, each
  // Samples in a run of equal counts share one quantisation error; weight each
  // by 1/sqrt(run length) so that a run counts as one reading (see the .cpp).
  bool collapse_repeated_counts = true;
  int max_iterations = 200;
  // Refine the least-squares fit under the quantiser's own likelihood (each
  // count puts the angle inside one cell), with edges jittered by
  // edge_jitter_counts counts (standard deviation). 0.02 counts is the
  // compromise between ideal and imperfect encoders (docs/benchmarks.md); the
  // commands take this default (workflow/drop_weight.hpp).
  bool cell_likelihood = true;
  double edge_jitter_counts = 0.02;
};

struct DropWeightFit {
  int direction = 1;
  double quantum_rad = 0;
  // The fitted model, in the direction of motion. Standard deviations from the
  // Ceres covariance, scaled by the residuals' reduced chi-square when it
  // exceeds one.
  DropWeightParams params = DropWeightParams::Zero();  // c, t0, td, a1, a2
  Eigen::Matrix<double, 5, 5> covariance = Eigen::Matrix<double, 5, 5>::Zero();
  double initial_angle_rad = 0, release_time_s = 0, detach_time_s = 0, stop_time_s = 0;
  double release_time_s_stddev = 0, detach_time_s_stddev = 0;
  double accel_rad_s2 = 0, accel_rad_s2_stddev = 0;  // a1
  double decel_rad_s2 = 0, decel_rad_s2_stddev = 0;  // a2
  // Eqs. 23-25 and their standard deviations (m_w, r_p, g taken as exact).
  double tau_g_Nm = 0, tau_g_Nm_stddev = 0;
  double inertia_kgm2 = 0, inertia_kgm2_stddev = 0;
  double friction_torque_Nm = 0, friction_torque_Nm_stddev = 0;
  // Quality.
  double rmse_rad = 0;      // unweighted residual RMS over all samples
  double chi2_per_dof = 0;  // weighted, in units of q^2 / 12
  bool converged = false;
  bool cell_likelihood = false;  // the refinement under the quantiser's likelihood was used
  int iterations = 0;
  std::size_t samples_rest = 0, samples_accelerating = 0, samples_coasting = 0, samples_stopped = 0;
  std::vector<std::string> warnings;  // fit usable, but something to look at
};

// Detects the phases, fits the piecewise model, applies eqs. 23-25.
// Throws boram::Error (nothing to write) when detection fails, when the fit
// did not converge, when a phase of the fitted model has fewer than
// min_phase_samples samples, or when J or tau_f is not positive.
DropWeightFit fit_drop_weight(const EncoderTrace& trace, const DropWeightSetup& setup,
                              const DropWeightOptions& options = {});

// Throws boram::Error when the fit's J or tau_f is not positive (called by
// fit_drop_weight).
void check_drop_weight_physical(const DropWeightFit& fit);

}  // namespace boram
