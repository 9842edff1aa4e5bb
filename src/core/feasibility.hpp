// Is a disturbance survivable at all? A trajectory-optimisation oracle on
// Ceres: does any input within the drive's voltage limit keep the balancing
// robot up through a disturbance and bring it to rest, whatever the
// controller? docs/feasibility.md states the formulation and assumptions.
//
// The model is the plant's (core/plant.hpp, docs/simulation.md): the
// nonlinear rigid-body equations of the BoRam paper (eqs. 7-13 without the
// small-angle approximation, the 2x2 system of balance_accelerations, the
// centre of gravity psi = theta + cg_offset), both motors by eq. 26 with
// eq. 6 (no inductance: tau = (K/R) u - (K^2/R) w_enc, w_enc = x_dot/r -
// theta_dot as in eq. 22) and Coulomb friction smoothed by tanh(w_enc / ws)
// (plus the viscous b w_enc). The input u is the mean voltage across each
// motor's terminals, the same for both wheels, held for each interval
// (zero-order hold), bounded by what the drive can deliver at full duty
// (feasibility_drive). The switching ripple of the PWM and the motor's
// inductance are averaged out.
//
// Multiple shooting: the states at the knots and the inputs are the
// parameters; the defects (the knot's state minus the RK4 integration of the
// previous knot over the interval) are residuals, the input bounds and the
// fall threshold (on the knots' theta) and the terminal box (the last knot
// near rest at the shifted equilibrium theta = -cg_offset, no speed: the only
// standstill with zero motor torque) Ceres parameter bounds. A first solve
// adds a small input regularisation and a pull towards exact rest (to leave
// a well-posed problem), a second one drops them and asks for the defects
// alone. The starts: rollouts of three saturated LQRs on the oracle's own
// model, then a ramp. Pure computation.
#pragma once

#include <array>
#include <limits>
#include <string>
#include <vector>

#include "core/closed_loop.hpp"
#include "core/drive_inverse.hpp"
#include "core/envelope.hpp"
#include "core/plant.hpp"
#include "core/robot.hpp"

namespace boram {

// The plant as the oracle sees it: the robot, each wheel's motor, and the
// mean voltage the drive can put across a motor at full duty, each way.
struct FeasibilityPlant {
  RobotParams robot;
  std::array<double, 2> K_Nm_per_A{}, R_ohm{};  // left, right
  double max_forward_V = 0;                     // the largest mean motor voltage forward (> 0)
  double max_backward_V = 0;                    // the largest backward, as a positive number
  double viscous_friction_Nm_s_per_rad = 0;
};

// The oracle's plant for a robot and the simulation's drive
// (SimulationParams as closed_loop_setup builds it): each wheel's K and R
// (SimulationParams::wheel), and at full duty, in each direction, the
// smaller of the two wheels' mean voltages (both wheels get one u):
// supply_V minus that direction's driver drop for the plant's average and
// switching models (at full duty the L293D conducts all period, whatever
// the decay mode), the averaged H-bridge's mean voltage at zero back-emf
// when `averaged_hbridge`, and the duty limit of voltage_limit_V. Throws
// boram::Error for a robot the oracle cannot use or a drive with no voltage.
FeasibilityPlant feasibility_plant(const RobotParams& robot, const SimulationParams& sim);

struct FeasibilityOptions {
  double interval_s = 0.02;  // knot spacing, the input's zero-order hold
  int substeps = 4;          // RK4 steps within an interval
  // The horizon from the disturbance: 0 takes the scenario's remaining time
  // (duration_s - theta_step_time_s).
  double horizon_s = 0;
  double fall_threshold_rad = 1.5;  // |theta| at every knot stays within this
  // The terminal box: the last knot within these of rest at the shifted
  // equilibrium (theta - target, x_dot, theta_dot), from where a linear
  // feedback takes it the rest of the way (track_on_plant's hold).
  double terminal_theta_rad = 0.01;
  double terminal_x_dot_m_s = 0.01;
  double terminal_theta_dot_rad_s = 0.05;
  double friction_smoothing_rad_s = 0.05;  // ws of tanh(w_enc / ws)
  // Feasible when every defect (in the state's SI units: m, rad, m/s,
  // rad/s) is at most this, the last knot within the terminal box.
  double tolerance = 1e-6;
  // Infeasible when the pure-feasibility solve converged (from every start)
  // with a residual above this; in between: undetermined.
  double infeasible_above = 1e-3;
  int max_iterations = 300;
  double input_weight = 1e-2;  // the first solve's regularisation of u / u_max
};

enum class FeasibilityStatus {
  kFeasible,      // a trajectory within the tolerance was found
  kInfeasible,    // the solver converged from every start to a residual > infeasible_above
  kUndetermined,  // neither: not converged, or a residual in between
};
std::string to_string(FeasibilityStatus s);

struct FeasibilityResult {
  FeasibilityStatus status = FeasibilityStatus::kUndetermined;
  std::string reason;
  double max_defect = std::numeric_limits<double>::quiet_NaN();  // SI, largest over the knots
  // The last knot's distance from exact rest (SI, largest component; within
  // the terminal box when feasible).
  double terminal_error = std::numeric_limits<double>::quiet_NaN();
  double max_abs_theta_rad = 0;            // at the knots
  double max_abs_x_dot_m_s = 0;            // at the knots
  double max_abs_voltage_V = 0;            // the largest |u|
  std::array<double, 4> terminal_state{};  // x, theta, x_dot, theta_dot at the end
  double terminal_theta_target_rad = 0;    // -cg_offset
  int iterations = 0;                      // Ceres iterations, both solves, every start
  int starts = 0;                          // initial guesses tried
  bool converged = false;                  // the best start's final solve converged
  double solve_time_s = 0;                 // Ceres' own total time, every start
  double max_forward_V = 0, max_backward_V = 0;
  double start_s = 0, horizon_s = 0, interval_s = 0;
  // The trajectory: knot times (from the scenario's start), states and the
  // input held from each knot to the next (one fewer).
  std::vector<double> t_s;
  std::vector<std::array<double, 4>> state;
  std::vector<double> input_V;
};

// Searches for an input sequence from `state_at_disturbance` (x, theta,
// x_dot, theta_dot just before the scenario's theta step at
// theta_step_time_s; a tilt knock that is a jump is added to theta, one over
// theta_step_duration_s is the scenario's body-rate pulse) over the horizon, with
// the scenario's disturbances (its body-rate pulses and centre-of-gravity
// offset) in the dynamics. Throws boram::Error for unusable options or
// scenario.
FeasibilityResult solve_feasibility(const FeasibilityPlant& plant, const Scenario& scenario,
                                    const std::array<double, 4>& state_at_disturbance,
                                    const FeasibilityOptions& options = {});

// The oracle's equations of motion, for checks: d/dt of (x, theta, x_dot,
// theta_dot) under input u [V], with the disturbances.
std::array<double, 4> feasibility_derivative(const FeasibilityPlant& plant,
                                             const std::array<double, 4>& z, double u_V,
                                             double cg_offset_rad, double body_rate_rad_s,
                                             double friction_smoothing_rad_s);

// The oracle's trajectory run on a plant (core/plant.hpp, e.g. the switching
// L293D the oracle averages out): a controller that exists, feedforward plus
// feedback, v = u_k - K (z - z_k) with z_k and u_k the knot and input of the
// sample's interval and K `feedback`'s gains (its ts_s must be the oracle's
// interval), the state measured exactly, the duty by `inverse` (the
// drive's inverse as the firmware applies it; plant_hbridge gives the
// plant's own drive). It starts at the trajectory's first knot and runs its horizon with
// the scenario's disturbances, then holds the robot with the same
// feedback about rest there (theta = the target, at the last knot's x) for
// kTrackingHold_s (the shifted centre of gravity, no pulses).
inline constexpr double kTrackingHold_s = 6.0;
struct TrackingResult {
  bool stayed_up = true;
  double max_abs_theta_rad = 0;
  double max_abs_voltage_V = 0;         // commanded, before the duty's clamp
  std::array<double, 4> final_state{};  // x, theta, x_dot, theta_dot
  double final_theta_error_rad = 0;     // theta - the trajectory's terminal target
  bool settled = false;                 // within 0.01 rad, 0.01 m/s and 0.05 rad/s after the hold
};
TrackingResult track_on_plant(const FeasibilityResult& trajectory, const Scenario& scenario,
                              const RobotParams& plant_robot, const SimulationParams& sim,
                              const BalanceDesign& feedback, const DriveInverse& inverse);

// The plant's drive (SimulationParams, core/plant.hpp) as core/drive_model's
// HBridge, for its inverse (core/drive_inverse.hpp): the switching L293D's
// decay, drops and inductance, the averaged H-bridge as it is, or the average
// model (no inductance).
HBridge plant_hbridge(const SimulationParams& sim);

// The physical limit: the largest disturbance of `kind`
// (envelope_scenario's contract: from standing still, alone, 1 s into an
// 8 s run) for which a bounded input exists, by doubling from `first` and
// then bisection to `relative_resolution`.
struct PhysicalLimit {
  double largest_feasible = 0;
  // The smallest size not shown feasible (infinite when none up to the cap)
  // and whether the oracle proved it infeasible there (else undetermined).
  double smallest_not_feasible = std::numeric_limits<double>::infinity();
  bool upper_infeasible = false;
  bool capped = false;
  int solves = 0;
  double solve_time_s = 0;
};
PhysicalLimit find_physical_limit(const FeasibilityPlant& plant, EnvelopeKind kind,
                                  const FeasibilityOptions& options = {},
                                  double relative_resolution = 0.02);

// A necessary condition, in closed form: at the moment the centre of gravity
// moves by `cg_offset_rad` with the robot standing still, the body can only
// start back towards upright if both motors' stall torque at full voltage
// (less friction), seen through the coupling of eqs. 11-13, exceeds the
// gravity torque M g l sin(cg_offset):
//   (2 (K/R) u_max - 2 tau_f) (1 + M l cos(psi) / (r a11)) > M g l sin(psi),
// a11 = M + 2 m + 2 J / r^2. Returns the largest such offset [rad] (the
// smaller voltage of the two directions); beyond it no input keeps theta
// from first increasing. It is not sufficient: the back-emf of the wheels
// that must run under the body limits the shift long before.
double stall_cg_limit_rad(const FeasibilityPlant& plant);

}  // namespace boram
