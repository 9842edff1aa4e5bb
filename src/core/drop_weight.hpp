// Drop-weight identification of the actuator assembly's inertia J, Coulomb
// friction tau_f and (when the evidence asks for it) viscous friction b (the
// seed paper's section 6.1, eqs. 23-25), from the encoder counts of one run.
// Pure computation: no files, no printing.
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
//
// With viscous friction b the two phases are linear ODEs instead,
//   (J + m_w r_p^2) w_dot = m_w g r_p - tau_f - b w    (eqs. 23-24)
//   J w_dot = -tau_f - b w                             (eq. 25 plus b w)
// whose solutions approach a terminal rate exponentially (drop_weight.cpp).
// a1 and a2 are then the accelerations at zero rate, so eqs. 23-25 still
// give J and tau_f from them, and b = k J with k the coasting decay rate.
// Both structures are fitted and one is chosen by evidence (BIC, with a
// likelihood-ratio test of b; docs/drop-weight.md).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/constants.hpp"

namespace boram {

// The paper's drop-weight rig (Table 2; experiments/drop-weight.toml): the
// load's mass and the radius of the rim its string is wound on.
inline constexpr double kPaperRigLoadMass_kg = 0.059;
inline constexpr double kPaperRigPulleyRadius_m = 0.0293;

// A drop-weight run's wheel must turn at least this many encoder counts from
// its first sample for there to be a drop to fit.
constexpr std::int64_t kDropWeightMinMotionCounts = 8;

// The apparatus: the hanging weight and the rim it is wound on.
struct DropWeightSetup {
  double load_mass_kg = 0;                      // m_w
  double pulley_radius_m = 0;                   // r_p
  double gravity_m_s2 = kStandardGravity_m_s2;  // g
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

// The friction structure of a fit.
enum class DropWeightFriction { kCoulomb, kCoulombViscous };
// "coulomb" or "coulomb+viscous".
const char* drop_weight_friction_name(DropWeightFriction f);

// The angle of the viscous model: p = [c, t0, td, a1, a2] as above,
// decay_per_s = k = b / J >= 0 (the coasting phase's decay rate; the
// accelerating phase's is k (g - r_p a1) / (g - r_p a2) = b / (J + m_w r_p^2)).
// k = 0 is exactly drop_weight_angle.
double drop_weight_viscous_angle(double t_s, const DropWeightParams& p, double decay_per_s,
                                 double pulley_radius_m, double gravity_m_s2);
double drop_weight_viscous_rate(double t_s, const DropWeightParams& p, double decay_per_s,
                                double pulley_radius_m, double gravity_m_s2);

// Eqs. 23-25 with b = k J: d(tau_g, J, tau_f, b) / d(a1, a2, k).
Eigen::Matrix<double, 4, 3> drop_weight_viscous_jacobian(double accel_rad_s2, double decel_rad_s2,
                                                         double decay_per_s,
                                                         const DropWeightSetup& setup);

// One structure's fit, for the comparison.
struct DropWeightStructureFit {
  DropWeightFriction friction = DropWeightFriction::kCoulomb;
  int parameters = 5;  // 5 (Coulomb) or 6 (Coulomb + viscous)
  double chi2 = 0;     // weighted least-squares sum, in units of sigma_q^2 (stage 1)
  double bic = 0;      // chi2 / s + parameters ln(n_eff), s the shared noise scale
  double aic = 0;      // chi2 / s + 2 parameters (reported, not used to choose)
  double inertia_kgm2 = 0, friction_torque_Nm = 0, viscous_friction_Nm_s_per_rad = 0;
};

// Speed-dependent braking that neither friction structure explains (the
// driver's clamp diodes conducting on a connected motor): the coasting phase
// cut into windows, each window's deceleration against its rate, a straight
// line (Coulomb + viscous) against a line with a hinge at the rate w_c.
struct DropWeightBraking {
  bool detected = false;
  bool in_pull = false;  // found in the pull (the wheel speeding up), not the coast
  std::size_t windows = 0;
  double hinge_rate_rad_s = 0;           // w_c: braked above this rate
  double chi2_line = 0, chi2_hinge = 0;  // of the window decelerations, noise-scaled
  double top_rate_rad_s = 0;             // the fastest window's rate
  double top_decel_rad_s2 = 0;           // its measured deceleration (negative)
  double line_decel_rad_s2 = 0;          // what friction below w_c predicts there
};
DropWeightBraking detect_drop_weight_braking(const std::vector<double>& t_s,
                                             const std::vector<double>& theta_rad,
                                             double quantum_rad, double detach_time_s,
                                             double stop_time_s);
// The same test on the pull, from the release to the detach: each window's
// acceleration against its rate (constant for Coulomb friction, a line for
// viscous), so a brake that acts while the weight still pulls is seen when
// the coast that follows is too short to show it. `top_decel_rad_s2` and
// `line_decel_rad_s2` then hold accelerations (positive).
DropWeightBraking detect_drop_weight_braking_in_pull(const std::vector<double>& t_s,
                                                     const std::vector<double>& theta_rad,
                                                     double quantum_rad, double release_time_s,
                                                     double detach_time_s);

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
  // Fit Coulomb + viscous friction too and choose by evidence; false fits
  // Coulomb friction only.
  bool consider_viscous = true;
  // The likelihood-ratio test of b > 0 must also pass at this level.
  double viscous_significance = 0.01;
  // Look for speed-dependent braking in the coasting phase.
  bool detect_braking = true;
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
  // With viscous friction, a1 and a2 are the accelerations at zero rate and
  // tau_g is the string's torque at the release.
  double tau_g_Nm = 0, tau_g_Nm_stddev = 0;
  double inertia_kgm2 = 0, inertia_kgm2_stddev = 0;
  double friction_torque_Nm = 0, friction_torque_Nm_stddev = 0;
  // The chosen friction structure; b and k are 0 (stddev 0) for Coulomb.
  DropWeightFriction friction = DropWeightFriction::kCoulomb;
  double viscous_friction_Nm_s_per_rad = 0, viscous_friction_Nm_s_per_rad_stddev = 0;
  double decay_per_s = 0;                        // k = b / J
  double pulley_radius_m = 0, gravity_m_s2 = 0;  // for the model's rate term
  // The evidence: both structures (coulomb first; one entry when the viscous
  // structure was not fitted), the likelihood ratio of b and its p-value.
  std::vector<DropWeightStructureFit> structures;
  double n_effective = 0;       // sum of squared weights: the readings
  double noise_scale = 1;       // s = max(1, chi2 / dof of the larger model)
  double likelihood_ratio = 0;  // (chi2_coulomb - chi2_viscous) / s
  double viscous_p_value = 1;   // of likelihood_ratio under b = 0 (chi-square, 1 dof)
  DropWeightBraking braking;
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

// The fitted model's angle and rate at t (the chosen structure).
double drop_weight_fitted_angle(double t_s, const DropWeightFit& fit);
double drop_weight_fitted_rate(double t_s, const DropWeightFit& fit);

// Planning a run (eqs. 23-24): how fast the wheel turns at the detach for a
// drop and a weight, against the speed at which a connected driver's clamp
// diodes start to brake it (back-emf K w above supply + 2 diode drops).
struct DropWeightPlanInput {
  double inertia_kgm2 = 0;              // J
  double friction_torque_Nm = 0;        // tau_f
  double torque_constant_Nm_per_A = 0;  // K (V s/rad)
  double supply_V = 0;
  double diode_drop_V = 0.7;
  double drop_m = 0;  // D: string unwound when it leaves the rim
  DropWeightSetup setup;
};
struct DropWeightPlan {
  double accel_rad_s2 = 0;               // a1 = (m g r_p - tau_f) / (J + m r_p^2)
  double detach_rate_rad_s = 0;          // w = sqrt(2 a1 D / r_p)
  double back_emf_V = 0;                 // K w
  double clamp_V = 0;                    // supply + 2 V_diode
  double clamp_rate_rad_s = 0;           // clamp_V / K
  double max_drop_m = 0;                 // the largest D with K w <= clamp_V, this mass
  double max_mass_kg = 0;                // the largest mass with K w <= clamp_V, this drop
  bool max_mass_unbounded = false;       // any mass keeps K w below clamp_V (a1 < g / r_p bound)
  bool leads_must_be_unplugged = false;  // K w > clamp_V
};
// Throws boram::Error naming a value that is not positive (tau_f, diode drop:
// not negative), or a weight too light to overcome tau_f.
DropWeightPlan plan_drop_weight(const DropWeightPlanInput& in);

}  // namespace boram
