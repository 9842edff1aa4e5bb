// The figure of each command, built from exactly the result structs the
// command computed (no math here beyond placing things on axes). Each
// function returns a plot::Figure; plot::write_figure draws it.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "core/drop_weight.hpp"
#include "core/imu_kalman.hpp"
#include "core/motor_model_fit.hpp"
#include "core/servo.hpp"
#include "core/swing.hpp"
#include "core/torque_speed.hpp"
#include "present/plot.hpp"

namespace boram::figures {

// The files' names without their folders, joined by ", " (for titles).
std::string file_names(const std::vector<std::string>& paths);

// `boram gains`: the closed-loop poles (eigenvalues of Ad - Bd K) in the
// z-plane with the unit circle and the open-loop poles (eigenvalues of Ad),
// beside a close-up of the region the poles occupy. `sources` names the
// parameter files.
plot::Figure gains(const BalanceDesign& design, const std::string& sources);

// `boram fit drop-weight` (the paper's Figure 8, better): the encoder angle
// and its rate against time with the fitted phases, release, detach and stop
// marked, and the residuals in encoder counts. `source` names the log.
plot::Figure drop_weight(const DropWeightFit& fit, const EncoderTrace& trace,
                         const std::string& source, const std::string& wheel);

// `boram fit torque-speed` (the paper's Figures 10 and 11): each step's
// measured spin-up against its fit, and the torque-speed line of each duty.
// `runs` are the logs' runs the curves were fitted on (matched by source).
plot::Figure torque_speed(const std::vector<TorqueSpeedRun>& runs,
                          const std::vector<TorqueSpeedCurve>& curves, std::size_t reference,
                          const std::string& sources);

// `boram compare-pwm`: the torque-speed lines at each PWM frequency side by
// side on the same axes, each frequency's slope spread annotated, and the
// slopes against duty for every frequency.
struct PwmGroup {
  double pwm_hz = 0;
  std::vector<TorqueSpeedCurve> curves;
  std::size_t reference = 0;
  double slope_spread = 0;  // NaN with fewer than two curves
  bool recommended = false;
};
plot::Figure compare_pwm(const std::vector<PwmGroup>& groups, const std::string& sources);

// `boram simulate` (the paper's Figure 25): wheel position with its
// reference, body angle and motor voltage against time, the voltage limit
// drawn and the samples in saturation shaded, the scenario's events marked.
plot::Figure simulate(const ClosedLoopResult& result, const Scenario& scenario,
                      const std::string& sources);

// `boram kalman` (the paper's Figures 4 and 5): the accelerometer's angle
// (eq. 21), the raw gyro integrated and the Kalman filter's angle against
// time, the still stretch shaded; below, the filter's gyro-bias estimate
// with the bias measured on the still stretch. `source` names the log.
plot::Figure kalman(const ImuAnalysis& analysis, const std::string& source);

// `boram validate`: per log, the measured and predicted wheel speed against
// time (with the duty on a second panel scale), and the residual.
struct ValidationTrace {
  std::string name;  // the log
  std::vector<double> t_s, measured_rad_s, predicted_rad_s, duty;
  double fit_percent = 0;
};
plot::Figure validation(const std::vector<ValidationTrace>& traces, const std::string& model);

// `boram fit motor`: what the drive does. Above, the wheel's steady speed
// against the commanded duty: the chosen model's at each PWM frequency of
// the runs, the ideal drive's (v = duty x supply, eq. 26) and the speeds the
// runs settled at. Below, the mean voltage the motor sees against duty, at
// rest and at the steady speed, beside duty x supply: the driver's drop,
// the dead band and, in discontinuous conduction, the voltage above it.
plot::Figure motor_model(const MotorModelFit& fit, const std::vector<MotorRun>& runs,
                         const std::string& sources);

// `boram fit swing`: per run, the body's angle from hanging straight down
// (the mean of the encoders) measured and as the fitted pendulum swings it,
// and the residual in encoder counts.
plot::Figure swing(const SwingFit& fit, const std::string& sources);

// `boram servo`: the reference step, the shaft's angle (and what the encoder
// read) against time; below, the voltage the controller asked for and the one
// the supply gave, with the supply's limits (the paper's Figures 17 and 19).
plot::Figure servo(const ServoResponse& response, const ServoController& controller,
                   double supply_V, bool linear, const std::string& sources);

// `boram servo --compare`: per wheel, the encoder angle measured and as the
// model's loop gives it, with the reference; below, the voltage each drove
// (the paper's Figures 17 and 19, measured against simulated).
plot::Figure servo_compare(const ServoRun& run, const std::array<ServoWheelComparison, 2>& wheels,
                           const std::string& model, const std::string& sources);

}  // namespace boram::figures
