// Torque constant K and resistance R from torque-speed runs (section 6.2 of
// the BoRam paper, eq. 26 and Table 3), by fitting the encoder angle of each
// constant-duty step with the closed-form solution of the actuator's ODE,
// and a joint fit of J, tau_f, K and R over drop-weight and torque-speed runs
// together. Pure computation on plain arrays; no files, no printing.
//
// The actuator during a step of voltage v = duty * supply_V, from rest:
//   J_eff w_dot = (K/R) v - (K^2/R) w - s tau_f + tau_g          (eq. 26, eq. 8)
// with s = sgn(w), J_eff = J + m r_p^2 and tau_g = s_g m g r_p when a weight m
// hangs on a string round a pulley of radius r_p (otherwise J_eff = J,
// tau_g = 0). Its solution from rest at t0 (tau = t - t0 >= 0):
//   w(tau)     = w_inf (1 - e^(-tau/T))
//   theta(tau) = theta0 + w_inf (tau - T (1 - e^(-tau/T)))
// with T = J_eff / (K^2/R) and w_inf = ((K/R) v + tau_g - s tau_f) / (K^2/R).
// Each step's fit gives w_inf and T; with J and tau_f known they give the
// torque-speed line tau = (K/R) v - (K^2/R) w: slope -K^2/R = -J_eff/T,
// intercept K v / R = J_eff w_inf / T + s tau_f - tau_g; then (eq. 26)
//   K = -slope * v / intercept,  R = K v / intercept.
#pragma once

#include <Eigen/Dense>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace boram {

// One wheel of one torque-speed log, as plain arrays (one entry per row).
struct TorqueSpeedRun {
  std::string source;                 // names the log in messages ("run.csv (left wheel)")
  std::vector<double> t_s;            // strictly increasing
  std::vector<double> angle_rad;      // encoder angle: counts * 2 pi / cpr
  std::vector<double> duty;           // signed duty applied during [t_i, t_i+1)
  double supply_V = 0;                // v = duty * supply_V
  double encoder_resolution_rad = 0;  // 2 pi / cpr
  double pwm_hz = 0;                  // reported with each curve (0: unknown)
  double load_mass_kg = 0;            // hanging weight (0: none)
  double pulley_radius_m = 0;
  double load_torque_sign = -1;  // s_g: +1 when the weight pulls the wheel forward
};

// J and tau_f, known (fit torque-speed) or the starting point (joint fit).
struct Mechanics {
  double inertia_kgm2 = 0;         // J
  double friction_torque_Nm = 0;   // tau_f
  double inertia_kgm2_stddev = 0;  // propagated into K and R when given
  double friction_torque_Nm_stddev = 0;
  double gravity_m_s2 = 9.81;
};

// A constant-duty step found in the duty column: rows [first, end).
struct DutyStep {
  std::size_t first = 0, end = 0;
  double duty = 0;
};

// Maximal runs of rows at the same non-zero duty (within 1e-4), in order.
std::vector<DutyStep> find_duty_steps(const std::vector<double>& duty);

struct TorqueSpeedCurve {
  std::string source;
  double pwm_hz = 0;
  double duty = 0;
  double voltage_V = 0;
  double start_s = 0;  // the first row at this duty
  double duration_s = 0;
  std::size_t samples = 0;  // rows in the fit
  // The torque-speed line (eq. 26) and the constants it gives.
  double slope_Nm_s_per_rad = 0, slope_Nm_s_per_rad_stddev = 0;
  double intercept_Nm = 0, intercept_Nm_stddev = 0;
  double K_Nm_per_A = 0, K_Nm_per_A_stddev = 0;
  double R_ohm = 0, R_ohm_stddev = 0;
  // The fitted spin-up itself.
  double time_constant_s = 0, time_constant_s_stddev = 0;
  double final_speed_rad_s = 0, final_speed_rad_s_stddev = 0;
  double start_offset_s = 0;  // fitted t0 minus start_s
  double rmse_rad = 0;
  int iterations = 0;
};

// The per-curve constants of one run are one motor's: curves whose K or R
// lie more than kCurvesAgreeSigmas combined standard deviations apart, and
// spread by more than kCurvesAgreeRelative, say that eq. 26 with v = duty x
// supply does not hold. The warning naming `source`, the ranges and the
// likely cause (the drive), or nothing when they agree.
constexpr double kCurvesAgreeSigmas = 5;
constexpr double kCurvesAgreeRelative = 0.03;
// A step the wheel did not turn in (under 3 encoder counts from its first
// row to its last): inside the dead band, where the drive's torque at rest
// is at most the friction tau_f. Evidence about the drive (boram fit motor
// fits it so), not a torque-speed curve: eq. 26 has nothing to fit there.
struct DeadBandStep {
  std::string source;  // the log, as TorqueSpeedRun::source
  std::string name;    // the step, as the messages name it ("... step 1 at t = ... (duty ...)")
  double pwm_hz = 0;
  double duty = 0;
  double voltage_V = 0;  // duty * supply_V
  double start_s = 0, duration_s = 0;
  double moved_counts = 0;  // encoder counts from the step's first row to its last
};
struct TorqueSpeedFit {
  std::vector<TorqueSpeedCurve> curves;  // the steps the wheel turned in, in order
  std::vector<DeadBandStep> dead_band_steps;
  std::vector<std::string> warnings;
};
std::optional<std::string> curves_disagreement(const std::vector<TorqueSpeedCurve>& curves,
                                               const std::string& source);

// Fits every step of `run` with J and tau_f given; a step the wheel does not
// turn in is a DeadBandStep (with a warning when the curves' eq. 26 says
// the wheel should have turned there). Throws boram::Error, with
// `run.source` and the step's time and duty in the message, for: no step in
// the duty column, a step that does not start from rest, a step too short
// (fewer than 10 rows; shorter than its fitted time constant, or than three
// of them with the slope uncertain to more than 2 %), a motor that never
// moves in any step, a fit that does not converge or whose parameters are
// not identifiable, non-physical results (K or R not positive), a
// non-positive J, negative tau_f or missing supply voltage.
struct TorqueSpeedOptions {
  int max_iterations = 200;  // per step's Ceres solve
};
TorqueSpeedFit fit_torque_speed(const TorqueSpeedRun& run, const Mechanics& mech,
                                const TorqueSpeedOptions& options = {});

// The reference curve: the one with the smallest |slope| (the paper's choice:
// the conservative torque estimate avoids overshoot), or the one whose duty
// is nearest `reference_duty` (within 0.005, else boram::Error).
std::size_t reference_curve(const std::vector<TorqueSpeedCurve>& curves,
                            std::optional<double> reference_duty = std::nullopt);

// Eq. 26 read backwards: K and R from one torque-speed line at voltage v.
struct MotorConstants {
  double K_Nm_per_A = 0;
  double R_ohm = 0;
};
MotorConstants constants_from_line(double slope_Nm_s_per_rad, double intercept_Nm,
                                   double voltage_V);

// Relative spread of slopes: population standard deviation over |mean|.
double slope_spread(const std::vector<TorqueSpeedCurve>& curves);

// ---- Joint fit: J, tau_f, K, R in one problem -------------------------------

// A drop-weight log's wheel (eqs. 23-25): at rest, the weight released, the
// string leaves the rim, the wheel coasts to a stop. Modelled as in the
// drop-weight fit (core/drop_weight.hpp), whose phase detection starts it.
struct DropWeightRun {
  std::string source;
  std::vector<double> t_s;
  std::vector<std::int64_t> counts;  // cumulative encoder counts
  int encoder_cpr = 0;
  double load_mass_kg = 0;
  double pulley_radius_m = 0;
};

struct JointFit {
  // [J_kgm2, tau_f_Nm, K_Nm_per_A, R_ohm] and their full covariance.
  Eigen::Vector4d values = Eigen::Vector4d::Zero();
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();
  double rmse_rad = 0;  // over every residual
  std::vector<double> drop_weight_rmse_rad;
  std::vector<TorqueSpeedCurve> curves;  // each step's spin-up under the joint values
  int iterations = 0;
  std::vector<std::string> warnings;
};

// One Ceres problem over every row of every drop-weight run and every step
// of every torque-speed run, with J, tau_f, K, R shared and each step's and
// run's start, detach and offset as nuisance parameters; residuals weighted
// by each log's encoder resolution. `start` gives J and tau_f to start from
// (0: estimated from the drop-weight runs, eqs. 23-25). Needs at least one
// torque-speed run, and a drop-weight run or a loaded torque-speed run (else
// J, tau_f and R are only known up to a common scale). Throws boram::Error
// as fit_torque_speed, and when the drop-weight run shows no release.
JointFit fit_joint(const std::vector<DropWeightRun>& drops, const std::vector<TorqueSpeedRun>& runs,
                   const Mechanics& start);

}  // namespace boram
