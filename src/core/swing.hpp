// The swing test (docs/swing.md): the body's inertia and centre of gravity
// from the robot hanging by its held axle, the wheels clamped, let go from a
// deflection with the motors off. The body is then a pendulum about the axle
// (the balance model's eq. 11 with the axle still, x_dd = 0):
//
//   (I + M l^2 + J_d) theta_dd = M g l sin(theta) - c tanh(theta_d / eps) - b theta_d
//
// with theta = pi hanging straight down, J_d = 2 (J - m r^2 / 2) the two
// drives' inertia turning against the body (core/plant.hpp,
// swing_drive_inertia_kgm2), c the two drives' Coulomb friction and b an
// optional viscous term. A mass m_a added on the body's axis at d_a from the
// axle adds m_a d_a^2 to the inertia and m_a g d_a to the gravity moment.
//
// The fit integrates that pendulum (large angles: no small-angle period) over
// every sample of each run's free swing, against both encoders
// (enc = -(theta - theta_0) cpr / 2 pi) and the gyro (scale and bias free),
// each weighted by its noise, with Ceres. One run, or several with one
// set-up, needs l; runs with two or more set-ups (the plain body, and the body
// with a known added mass) give I and l together. Pure computation.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "core/balance_model.hpp"
#include "core/margins.hpp"
#include "core/robot.hpp"

namespace boram {

// One log's swing, in SI units.
struct SwingRun {
  std::string name;  // for messages: the log's path
  std::vector<double> t_s;
  // Each encoder's angle, -count 2 pi / cpr = theta - theta_0 (rad). Either
  // may be empty (not logged), not both.
  std::vector<double> enc_left_rad, enc_right_rad;
  // The gyro's rate, bias included (rad/s); empty: not logged. NaN marks a
  // sample the gyro or its converter clipped: it is not used.
  std::vector<double> gyro_rad_s;
  double encoder_quantum_rad = 0;  // 2 pi / cpr
  double gyro_quantum_rad_s = 0;   // one ADC count
  double added_mass_kg = 0, added_mass_distance_m = 0;
};

// What the fit is told about the robot.
struct SwingBody {
  double body_mass_kg = 0;  // M, everything that tilts above the axle
  // J_d = 2 (J - m r^2 / 2) and its standard deviation (from J's).
  double drive_inertia_kgm2 = 0, drive_inertia_kgm2_stddev = 0;
  double gravity_m_s2 = 9.81;
  // l, for runs with a single set-up; with two set-ups it is identified and
  // this is ignored.
  std::optional<double> cg_distance_m;
};

struct SwingOptions {
  // The Coulomb term's tanh width in the fit's model (rad/s): narrow enough
  // that the pendulum spends under a percent of a swing inside it.
  double friction_smoothing_rad_s = 0.01;
  double max_substep_s = 1e-3;  // RK4 steps between samples
  // Viscous friction is kept when it lowers chi-square by more than this (the
  // 0.1 % point of chi-square with one degree of freedom).
  double viscous_chi2_threshold = 10.83;
  int max_iterations = 200;
};

struct SwingRunFit {
  std::string name;
  double added_mass_kg = 0, added_mass_distance_m = 0;
  std::size_t first_row = 0, last_row = 0;  // the free swing fitted, inclusive
  double start_s = 0, end_s = 0;
  double deflection_rad = 0;  // |theta - pi| at the log's first row (held there)
  double theta_start_rad = 0, theta_dot_start_rad_s = 0;
  double gyro_bias_rad_s = 0;
  int zero_crossings = 0;          // of the swing, in the window
  double period_s = 0;             // from the zero crossings
  double encoder_quantum_rad = 0;  // one count
  double enc_rms_rad = 0;          // residual RMS, both encoders
  double gyro_rms_rad_s = 0;       // residual RMS (0 without a gyro)
  double enc_sigma_rad = 0;        // the weights of the final stage
  double gyro_sigma_rad_s = 0;
  double wheel_disagreement_rad = 0;  // RMS of left minus right (0 with one encoder)
  // The fitted run, for figures: time, measured and modelled angle theta -
  // pi (the mean of both encoders), measured and modelled gyro rate.
  std::vector<double> t_s, theta_measured_rad, theta_model_rad, gyro_measured_rad_s,
      gyro_model_rad_s;
};

struct SwingFit {
  bool cg_identified = false;                                    // two set-ups: l from the swings
  double inertia_kgm2 = 0, inertia_kgm2_stddev = 0;              // I, about the centre of gravity
  double cg_distance_m = 0, cg_distance_m_stddev = 0;            // l (given: stddev 0)
  double axle_inertia_kgm2 = 0, axle_inertia_kgm2_stddev = 0;    // I + M l^2
  double swing_inertia_kgm2 = 0, swing_inertia_kgm2_stddev = 0;  // + J_d: the plain pendulum's
  double gravity_moment_Nm = 0, gravity_moment_Nm_stddev = 0;    // M g l of the plain body
  double friction_torque_Nm = 0, friction_torque_Nm_stddev = 0;  // c, both drives
  bool viscous = false;  // b kept by the likelihood-ratio test
  double viscous_friction_Nm_s_per_rad = 0, viscous_friction_Nm_s_per_rad_stddev = 0;
  double viscous_chi2_drop = 0;  // chi-square without b minus with it
  bool gyro_used = false;
  double gyro_scale = 1, gyro_scale_stddev = 0;
  double chi2_per_dof = 0;
  // The residuals' lag-1 autocorrelation; the covariance is inflated by
  // (1 + rho) / (1 - rho) for it (docs/swing.md).
  double residual_lag1_autocorrelation = 0;
  int iterations = 0;
  bool converged = false;
  std::vector<SwingRunFit> runs;
  std::vector<std::string> warnings;
};

// Fits the runs. Throws boram::Error (naming the run) when a run shows no
// free swing of at least two full periods, when the two encoders disagree
// (a wheel turned in its clamp), when a single set-up comes without l, when
// the fit does not converge or its covariance cannot be computed, and when
// the result is not physical (I <= 0 or l <= 0), naming the likely cause.
SwingFit fit_swing(const std::vector<SwingRun>& runs, const SwingBody& body,
                   const SwingOptions& options = {});

// What a student with a stopwatch does: the period from the zero crossings and
// the small-angle pendulum, omega^2 = M g l / I_axle, per set-up; two set-ups
// solved for I and l. The benchmark's reference (and the fit's start).
struct SwingPeriodEstimate {
  double inertia_kgm2 = 0, cg_distance_m = 0, swing_inertia_kgm2 = 0, gravity_moment_Nm = 0;
  std::vector<double> period_s;  // per run
};
SwingPeriodEstimate swing_period_estimate(const std::vector<SwingRun>& runs, const SwingBody& body);

// What the swing changes downstream (the "what it changes"): the LQR
// designed (at `ts_s` with `weights`) from the files' I and l, and again from
// the swing's, everything else as the files give it. boram::Error as
// design_balance_controller throws it.
struct SwingEffect {
  RobotParams files, measured;
  BalanceDesign before, after;
  // The files' gains (before.K) on the swing's body (after's Ad, Bd): the
  // margins the robot really has if the files' I and l are flashed; nullopt
  // when that loop is not stable.
  std::optional<LoopMargins> files_gains_on_measured;
};
SwingEffect swing_effect(const RobotParams& robot, const SwingFit& fit, double ts_s,
                         const LqrWeights& weights);

}  // namespace boram
