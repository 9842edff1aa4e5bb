#include "core/balance_model.hpp"

#include <cmath>
#include <sstream>

#include "core/balance_mechanics.hpp"
#include "core/error.hpp"

namespace boram {
namespace {

void require_positive(double value, const char* name) {
  if (!(value > 0) || !std::isfinite(value)) {
    std::ostringstream why;
    why << name << " = " << value << " must be positive and finite";
    throw Error(why.str());
  }
}

}  // namespace

BalanceModel balance_model(const RobotParams& p) {
  require_positive(p.body_mass_kg, "body mass M [kg]");
  require_positive(p.body_inertia_kgm2, "body inertia I [kg m^2]");
  require_positive(p.body_cg_distance_m, "centre-of-gravity distance l [m]");
  require_positive(p.wheel_mass_kg, "wheel mass m [kg]");
  require_positive(p.wheel_radius_m, "wheel radius r [m]");
  require_positive(p.torque_constant_Nm_per_A, "torque constant K [N m/A]");
  require_positive(p.resistance_ohm, "resistance R [ohm]");
  require_positive(p.motor_inertia_kgm2, "actuator inertia J [kg m^2]");
  require_positive(p.gravity_m_s2, "gravity g [m/s^2]");
  // The mechanics of core/balance_mechanics.hpp linearised about upright and
  // still on level ground (sin psi = theta, cos psi = 1, theta_dot^2 = 0),
  // with both motors' torque from eq. 26 and eq. 22,
  //   T = 2 (K/R) (v - K (x_dot / r - theta_dot)):
  // each column of A and B is the accelerations for that state's (or the
  // input's) unit torque and gravity moment. In the paper's mechanics
  // (J_d = 0) this is eq. 20 from eqs. 18-19.
  const BalanceMassTerms k = balance_mass_terms(p);
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm, r = p.wheel_radius_m;
  const double a12 = k.body_moment_kg_m - k.drive_coupling_kg_m;
  const double det = k.mass_x_kg * k.tilt_inertia_kgm2 - a12 * a12;
  if (!(det > 0) || !std::isfinite(det)) {
    throw Error("the balance model's mass matrix is singular for these parameters");
  }
  // [x_ddot, theta_ddot] for a torque sum T and a gravity moment G on the body.
  auto accelerations = [&](double T, double G) {
    const double b1 = T / r, b2 = -T + G;
    return Eigen::Vector2d((b1 * k.tilt_inertia_kgm2 - a12 * b2) / det,
                           (k.mass_x_kg * b2 - a12 * b1) / det);
  };
  const double torque_per_volt = 2 * K / R;  // both motors, eq. 26
  BalanceModel model;
  model.A.setZero();
  model.B.setZero();
  model.A(0, 2) = 1;
  model.A(1, 3) = 1;
  model.A.block<2, 1>(2, 1) = accelerations(0, k.gravity_moment_Nm);
  model.A.block<2, 1>(2, 2) = accelerations(-torque_per_volt * K / r, 0);
  model.A.block<2, 1>(2, 3) = accelerations(torque_per_volt * K, 0);
  model.B.segment<2>(2) = accelerations(torque_per_volt, 0);
  return model;
}

BalanceDesign design_balance_controller(const RobotParams& p, double ts_s,
                                        const LqrWeights& weights) {
  for (int i = 0; i < 4; ++i) {
    if (!std::isfinite(weights.q(i)) || weights.q(i) < 0) {
      std::ostringstream why;
      why << "state weight q[" << i << "] = " << weights.q(i)
          << ": Q = diag(q) must be positive semi-definite (every weight >= 0)";
      throw Error(why.str());
    }
  }
  if (!(weights.r > 0) || !std::isfinite(weights.r)) {
    std::ostringstream why;
    why << "input weight r = " << weights.r << " must be positive";
    throw Error(why.str());
  }
  if (!(weights.q_integral >= 0) || !std::isfinite(weights.q_integral)) {
    std::ostringstream why;
    why << "integral weight q_integral = " << weights.q_integral
        << " must be >= 0 (0: no integrator)";
    throw Error(why.str());
  }
  BalanceDesign d;
  d.ts_s = ts_s;
  d.weights = weights;
  d.continuous = balance_model(p);
  DiscreteSystem sys = zero_order_hold(d.continuous.A, d.continuous.B, ts_s);
  d.Ad = sys.Ad;
  d.Bd = sys.Bd;
  d.controllability = controllability(d.Ad, d.Bd);
  if (d.controllability.rank < 4) {
    throw Error("the discrete model is not controllable (controllability matrix rank " +
                std::to_string(d.controllability.rank) + " < 4)");
  }
  // The loop: the plant, then xi (integral of x - x_ref), then u[k-1].
  d.integral = weights.q_integral > 0;
  const bool delayed = weights.latency_s != 0;
  const DelayedDiscreteSystem held =
      zero_order_hold_delayed(d.continuous.A, d.continuous.B, ts_s, weights.latency_s);
  d.Gamma0 = held.Gamma0;
  d.Gamma1 = held.Gamma1;
  const int xi = d.integral ? 4 : -1;
  const int up = delayed ? (d.integral ? 5 : 4) : -1;
  const int n = 4 + (d.integral ? 1 : 0) + (delayed ? 1 : 0);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n), B = Eigen::MatrixXd::Zero(n, 1);
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(n, n);
  A.topLeftCorner(4, 4) = d.Ad;
  Q.topLeftCorner(4, 4) = weights.q.asDiagonal();
  if (delayed) {
    A.block(0, up, 4, 1) = d.Gamma1;
    B.topRows(4) = d.Gamma0;
    B(up, 0) = 1;  // u[k] is the next step's u[k-1]
  } else {
    B.topRows(4) = d.Bd;
  }
  if (d.integral) {
    A(xi, 0) = ts_s;  // xi[k+1] = xi[k] + Ts x[k] (- Ts x_ref)
    A(xi, xi) = 1;
    Q(xi, xi) = weights.q_integral;
  }
  if (n > 4) {
    const Controllability c = controllability(A, B);
    if (c.rank < n) {
      throw Error(
          "the model augmented with the integrator or the held input is not "
          "controllable (rank " +
          std::to_string(c.rank) + " < " + std::to_string(n) + ")");
    }
  }
  Eigen::MatrixXd R(1, 1);
  R(0, 0) = weights.r;
  DareSolution dare = solve_dare(A, B, Q, R);
  d.P_loop = dare.P;
  d.P = dare.P.topLeftCorner(4, 4);
  d.dare_iterations = dare.iterations;
  d.dare_relative_residual = dare.relative_residual;
  d.K_loop = dlqr_gain(A, B, R, dare.P);
  d.K = d.K_loop.head(4);
  if (d.integral) d.K_integral = d.K_loop(xi);
  if (delayed) d.K_u = d.K_loop(up);
  d.A_loop = A;
  d.B_loop = B;
  if (d.integral) {
    // The reference enters through the integrator alone (no feedforward):
    // with the integrator K_x is about 2.5 times the plain design's, and
    // v = -K_x (x - x_ref) kicks hard enough at a step that the paper's
    // robot falls at a 0.6 m step, where the plain loop and the integrator
    // without the kick take 1 m (docs/balancing.md, "Integral action").
    d.Nbar = 0;
  } else {
    Eigen::RowVectorXd C = Eigen::RowVectorXd::Zero(n);
    C(0) = 1;
    d.Nbar = reference_gain(A, B, d.K_loop, C);
  }
  d.open_loop_poles = eigenvalues(d.Ad);
  d.closed_loop_poles = eigenvalues(A - B * d.K_loop);
  d.margins = loop_margins(A, B, d.K_loop, ts_s);
  return d;
}

}  // namespace boram
