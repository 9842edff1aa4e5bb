// The motor and its drive identified together (docs/drive-model.md): K and R
// of eq. 26 with the L293D's drop, clamp diodes, decay path and the motor's
// inductance (core/drive_model.hpp), fitted over every row of one or more
// runs (torque-speed steps, braked rests, validation runs: every duty, both
// directions, every PWM frequency given) by simulating the wheel under the
// recorded duties and comparing its angle with the encoder's. J, tau_f and
// the viscous friction b come from the drop-weight fit: on the bench b and the
// back-emf damping K^2/R act alike on every sample, so a torque-speed run
// cannot tell them apart. Pure computation; no files, no printing.
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <string>
#include <vector>

#include "core/drive_model.hpp"

namespace boram {

// One wheel of one log, as plain arrays.
struct MotorRun {
  std::string source;  // names the log and wheel in messages
  std::vector<double> t_s;
  std::vector<double> angle_rad;  // encoder angle: counts * 2 pi / cpr
  std::vector<double> duty;       // signed duty held over [t_i, t_i+1)
  double pwm_hz = 0;
  double supply_V = 0;
  double encoder_resolution_rad = 0;
  ZeroDuty zero_duty = ZeroDuty::kBrake;
};

// The drive structures compared, from the paper's to the full H-bridge.
enum class DriveStructure {
  kIdeal,          // v = duty * supply_V (the paper's section 6.2): K, R
  kResistiveDrop,  // v = duty * (supply_V - drop), no inductance: K, R, drop
  kSlowDecay,      // the H-bridge with slow decay: K, R, drop, diode, L
  kFastDecay,      // the H-bridge with fast decay: K, R, drop, diode, L
  // A MOSFET bridge (the TB6612FNG) with its short-brake slow decay: K, R,
  // the on-resistance held at MotorModelOptions::driver_on_resistance_ohm
  // (the wheel sees only R + R_on), no drop.
  kShortBrake,
};
std::string to_string(DriveStructure s);

struct WheelMechanics {
  double inertia_kgm2 = 0;                   // J
  double friction_torque_Nm = 0;             // tau_f
  double viscous_friction_Nm_s_per_rad = 0;  // b
};

struct MotorModelOptions {
  std::vector<DriveStructure> structures = {DriveStructure::kIdeal, DriveStructure::kResistiveDrop,
                                            DriveStructure::kSlowDecay, DriveStructure::kFastDecay};
  double initial_K_Nm_per_A = 0;  // 0: from the braked spin-downs and the first step
  double initial_R_ohm = 0;
  int max_iterations = 100;
  // A torque constant measured directly (the back-emf of a wheel turned by
  // hand or by a weight, read on an ADC pin): K then enters the fit as a
  // measurement with this standard deviation, and pins K and R apart.
  std::optional<double> measured_K_Nm_per_A;
  double measured_K_Nm_per_A_stddev = 0;
  // Also fit the chosen H-bridge structure with a drop per direction (the
  // forward and backward pairs of outputs differ, HBridge::drop_asymmetry_V),
  // as one more candidate that the information criterion takes or leaves.
  bool per_direction = true;
  // The encoder's quantisation in the chosen fit's uncertainty: refits of
  // the chosen model's own run quantised at this many encoder phases
  // (docs/drive-model.md, "Error bars and the encoder's quantisation"); 0 or
  // 1: the residuals' statistics alone.
  int quantisation_replicates = 8;
  // Also fit each H-bridge structure with a dead zone in its brake (the
  // L293D's sink transistor and clamp diode, HBridge::brake_drop_V), as one
  // more candidate each, when the runs brake a turning wheel.
  bool brake_dead_zone = true;
  // The MOSFET bridge's on-resistance (upper + lower switch) that
  // DriveStructure::kShortBrake holds: from the data sheet, since encoder
  // runs see only R + R_on.
  double driver_on_resistance_ohm = 0;
};

// A named parameter of one structure's fit, with its standard deviation.
struct FittedValue {
  // "K_Nm_per_A", "R_ohm", "driver_drop_V", "diode_drop_V", "inductance_H",
  // "driver_drop_asymmetry_V", "brake_drop_V"
  std::string name;
  double value = 0;
  double stddev = 0;
};

struct StructureFit {
  DriveStructure structure = DriveStructure::kIdeal;
  // The drop fitted per direction: one more parameter, the forward drop
  // minus the backward one (driver_drop_asymmetry_V).
  bool per_direction = false;
  // The brake fitted with a dead zone (brake_drop_V, HBridge::brake_drop_V):
  // an L293D's brake through a sink transistor and a clamp diode, which
  // stops braking below about 1.2 V of back-emf. One more parameter.
  bool brake_dead_zone = false;
  bool converged = false;
  std::string message;  // why not, when it did not converge
  WheelModel model;
  std::vector<FittedValue> values;
  Eigen::MatrixXd correlation;  // of `values`, in their order
  double rss = 0;               // sum of squared residuals, in encoder counts^2
  std::size_t samples = 0;
  double rmse_counts = 0;
  double bic = 0;  // n ln(RSS/n) + k ln n
  double aic = 0;  // n ln(RSS/n) + 2 k
  double residual_lag1_autocorrelation = 0;
  double covariance_inflation = 1;  // (1 + rho) / (1 - rho): the residuals' correlation
  int iterations = 0;
  // The driver's drop held at zero (no measured K): K, R, L and the diode drop
  // are then those of the equivalent motor behind a drop-free drive.
  bool drop_held = false;
  // The solver's own parameters, [ln K, ln R, drop_V, diode_V, ln L,
  // asymmetry_V, brake_V] (as many as the structure has; the asymmetry only
  // per direction, the brake only with its dead zone), and their covariance
  // (scaled as the values').
  std::vector<double> solver_parameters;
  Eigen::MatrixXd solver_covariance;
  // How many refits at other encoder phases the covariance includes (0: the
  // residuals' statistics alone; MotorModelOptions::quantisation_replicates).
  int quantisation_replicates = 0;
};

// What the data determine: K and R's correlation, the conditioning of the
// fit, and the two combinations the controller needs.
struct Identifiability {
  double K_R_correlation = 0;
  double condition_number = 0;  // of the parameters' correlation matrix
  double K_relative_stddev = 0, R_relative_stddev = 0;
  // Torque per commanded volt at stall, d(tau)/d(duty * supply_V) at w = 0
  // between the dead band and full duty [N m/V], and the back-emf damping
  // K^2/R [N m s/rad], with their standard deviations.
  double torque_per_volt_Nm_per_V = 0, torque_per_volt_Nm_per_V_stddev = 0;
  // The same backward (duty -0.5 to -1): equal to the forward one unless the
  // drop is fitted per direction.
  double torque_per_volt_backward_Nm_per_V = 0, torque_per_volt_backward_Nm_per_V_stddev = 0;
  double damping_Nm_s_per_rad = 0, damping_Nm_s_per_rad_stddev = 0;
  // True when K and R separately rest on the drive model's structure rather
  // than on the data: always without a measured K (the drive's scaling
  // symmetry, docs/drive-model.md), else when |correlation| > 0.95 or K or R
  // is known to worse than 5 %.
  bool K_and_R_rest_on_structure = false;
  bool K_measured = false;
  // Without a measured K, an H-bridge's K and R are fixed only up to the
  // drive's scaling symmetry: the runs fit the equivalent drop-free motor,
  // and the true one lies along (c K, c^2 R) for the driver's real drop
  // V_d = supply (1 - c). `K_and_R_undetermined` says so; the intervals then
  // run from V_d = kMaxDriverDrop_V (low ends) to V_d = 0 (high ends), and
  // the statistical standard deviations of K, R and the drive's voltages
  // mean nothing (they are of the equivalent motor).
  bool K_and_R_undetermined = false;
  double K_interval_Nm_per_A[2] = {0, 0};
  double R_interval_ohm[2] = {0, 0};
  std::string explanation;
};

// The largest drop of an L293D's two conducting outputs (the data sheet's
// V_CE(sat) of a source and a sink at 1 A, 1.8 V each, at most): the low end
// of K's and R's intervals when the runs cannot fix them.
inline constexpr double kMaxDriverDrop_V = 3.6;

struct MotorModelFit {
  std::vector<StructureFit> candidates;  // in the order asked
  std::size_t chosen = 0;                // the smallest BIC among those that converged
  Identifiability identifiability;
  std::vector<double> dead_band_duty;  // forward and backward, for the chosen model
  std::vector<std::string> warnings;
};

// A candidate's name: the structure's, with ", per direction" when its drop
// is fitted per direction.
std::string label(const StructureFit& f);

// Throws boram::Error naming the run for unusable input (no motion, columns
// of different lengths, no supply voltage, J not positive), and when no
// structure converged.
MotorModelFit fit_motor_model(const std::vector<MotorRun>& runs, const WheelMechanics& mech,
                              const MotorModelOptions& options = {});

// A stretch of constant duty long enough to settle, and the wheel's speed
// over its last 30 % (the least-squares slope of the encoder angle).
struct SteadySegment {
  double duty = 0;
  double pwm_hz = 0;
  double speed_rad_s = 0;
};
// The segments of `run` with a non-zero duty held for at least `min_length_s`.
std::vector<SteadySegment> steady_segments(const MotorRun& run, double min_length_s = 1.0);

// The model's simulation of one run (the fit's own: angle reset to the
// measured one at each change of duty when `segment_reset`).
WheelTrace simulate_run(const WheelModel& model, const MotorRun& run, bool segment_reset);

}  // namespace boram
