// The balance mechanics (core/balance_mechanics.hpp) against an independent
// derivation: the Lagrangian written from the parts' positions and rotation
// rates (the body's centre of gravity, the two axles, the wheels' own
// rotation and the drives' rotation relative to the body), its Euler-Lagrange
// equations formed by exact automatic differentiation (hyper-dual numbers:
// first and second derivatives to rounding), solved for the accelerations and
// compared with balance_accelerations to 1e-9. Then the linear model of `boram
// gains` (core/balance_model) against the plant's accelerations linearised by
// central differences, and the paper's mechanics (J_d = 0) against its eqs.
// 18-19.
#include "core/balance_mechanics.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "core/balance_model.hpp"
#include "core/error.hpp"
#include "core/plant.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace balance_mechanics_test {

// a + b e1 + c e2 + d e1 e2, with e1^2 = e2^2 = 0: f(x + e1 u + e2 w) carries
// f, its derivatives along u and w, and the second derivative along u and w.
struct HyperDual {
  double a = 0, b = 0, c = 0, d = 0;
};
HyperDual operator+(HyperDual x, HyperDual y) {
  return {x.a + y.a, x.b + y.b, x.c + y.c, x.d + y.d};
}
HyperDual operator-(HyperDual x, HyperDual y) {
  return {x.a - y.a, x.b - y.b, x.c - y.c, x.d - y.d};
}
HyperDual operator*(HyperDual x, HyperDual y) {
  return {x.a * y.a, x.a * y.b + x.b * y.a, x.a * y.c + x.c * y.a,
          x.a * y.d + x.b * y.c + x.c * y.b + x.d * y.a};
}
HyperDual operator*(double k, HyperDual x) { return {k * x.a, k * x.b, k * x.c, k * x.d}; }
HyperDual hsin(HyperDual x) {
  const double s = std::sin(x.a), c = std::cos(x.a);
  return {s, c * x.b, c * x.c, c * x.d - s * x.b * x.c};
}
HyperDual hcos(HyperDual x) {
  const double s = std::sin(x.a), c = std::cos(x.a);
  return {c, -s * x.b, -s * x.c, -s * x.d - c * x.b * x.c};
}

struct World {
  double M, I, l, m, r, Jw, Jd, g, slope, cg;
};

// The Lagrangian of the robot on a floor rising by `slope`, from the parts:
// z = [x, theta, x_dot, theta_dot]. Every velocity is the time derivative of
// a position written out here; nothing comes from core/.
HyperDual lagrangian(const World& w, const HyperDual z[4]) {
  const HyperDual x = z[0], th = z[1], xd = z[2], thd = z[3];
  const double ca = std::cos(w.slope), sa = std::sin(w.slope);
  const HyperDual psi = th + HyperDual{w.cg};
  // Axle: x along the floor. Centre of gravity: l from the axle at psi from
  // the vertical. Their velocities.
  const HyperDual axle_vx = ca * xd, axle_vy = sa * xd;
  const HyperDual cg_vx = axle_vx + w.l * (hcos(psi) * thd);
  const HyperDual cg_vy = axle_vy - w.l * (hsin(psi) * thd);
  const HyperDual axle_y = sa * x, cg_y = axle_y + w.l * hcos(psi);
  // Rates: each wheel turns at x_dot / r (rolling); each drive's rotor and
  // gears, reflected to the axle, at the wheel's rate relative to the body.
  const HyperDual wheel_rate = (1 / w.r) * xd;
  const HyperDual drive_rate = wheel_rate - thd;
  const HyperDual kinetic =
      0.5 * w.M * (cg_vx * cg_vx + cg_vy * cg_vy) + 0.5 * w.I * (thd * thd) +
      2.0 * (0.5 * w.m * (axle_vx * axle_vx + axle_vy * axle_vy) +
             0.5 * w.Jw * (wheel_rate * wheel_rate) + 0.5 * w.Jd * (drive_rate * drive_rate));
  const HyperDual potential = w.M * w.g * cg_y + 2 * w.m * w.g * axle_y;
  return kinetic - potential;
}

// d^2 L / dz_i dz_j at z (i, j in 0..3), or dL/dz_i with j < 0.
double derivative(const World& w, const double z0[4], int i, int j) {
  HyperDual z[4];
  for (int k = 0; k < 4; ++k) z[k].a = z0[k];
  z[i].b = 1;
  if (j >= 0) z[j].c = 1;
  const HyperDual L = lagrangian(w, z);
  return j >= 0 ? L.d : L.b;
}

// The accelerations from the Euler-Lagrange equations
//   sum_j L_{qd_i qd_j} qdd_j + sum_j L_{qd_i q_j} qd_j - L_{q_i} = Q_i,
// with the torque T doing work T d(x/r - theta): Q = [T/r, -T].
std::array<double, 2> euler_lagrange(const World& w, const double z[4], double T) {
  double Mm[2][2], rhs[2];
  const double Q[2] = {T / w.r, -T};
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) Mm[i][j] = derivative(w, z, 2 + i, 2 + j);
    rhs[i] = Q[i] + derivative(w, z, i, -1);
    for (int j = 0; j < 2; ++j) rhs[i] -= derivative(w, z, 2 + i, j) * z[2 + j];
  }
  const double det = Mm[0][0] * Mm[1][1] - Mm[0][1] * Mm[1][0];
  return {(rhs[0] * Mm[1][1] - Mm[0][1] * rhs[1]) / det,
          (Mm[0][0] * rhs[1] - Mm[1][0] * rhs[0]) / det};
}

using testing::paper_robot;

World world_of(const RobotParams& p, double slope, double cg) {
  const InertiaSplit s = inertia_split(p);
  return {
      p.body_mass_kg, p.body_inertia_kgm2, p.body_cg_distance_m, p.wheel_mass_kg, p.wheel_radius_m,
      s.wheel_kgm2,   s.drive_kgm2,        p.gravity_m_s2,       slope,           cg};
}

double rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-12); }

TEST(BalanceMechanics, AgreesWithTheLagrangianOfTheParts) {
  for (BalanceMechanics mech : {BalanceMechanics::kDriveOnBody, BalanceMechanics::kPaper}) {
    for (double jw : {-1.0, 1e-4}) {  // the disc's m r^2 / 2, and a file's J_w
      RobotParams p = paper_robot();
      p.mechanics = mech;
      p.wheel_inertia_kgm2 = jw;
      const BalanceMassTerms k = balance_mass_terms(p);
      for (double slope : {0.0, 0.0175, -0.05}) {
        for (double cg : {0.0, 0.1}) {
          const World w = world_of(p, slope, cg);
          const double states[][4] = {
              {0, 0, 0, 0}, {0.3, 0.2, -0.4, 1.7}, {-1, -0.9, 2.5, -3}, {2, 1.3, 0.1, 0.4}};
          for (const auto& z : states) {
            for (double T : {0.0, 0.05, -0.12}) {
              const std::array<double, 2> want = euler_lagrange(w, z, T);
              double xdd = 0, thdd = 0;
              balance_accelerations(k, z[1] + cg, z[3], T, slope, xdd, thdd);
              EXPECT_LT(rel(xdd, want[0]), 1e-9) << to_string(mech) << " slope " << slope;
              EXPECT_LT(rel(thdd, want[1]), 1e-9) << to_string(mech) << " slope " << slope;
            }
          }
        }
      }
    }
  }
}

TEST(BalanceMechanics, TheEnergyIsTheLagrangiansHamiltonian) {
  // With the floor's potential: E = sum qd_i dL/dqd_i - L (the kinetic plus
  // potential energy of the parts).
  RobotParams p = paper_robot();
  p.mechanics = BalanceMechanics::kDriveOnBody;
  const BalanceMassTerms k = balance_mass_terms(p);
  const World w = world_of(p, 0.03, 0.05);
  const double z[4] = {0.7, -0.4, 1.1, -2.2};
  HyperDual hz[4];
  for (int i = 0; i < 4; ++i) hz[i].a = z[i];
  const double L = lagrangian(w, hz).a;
  const double H = z[2] * derivative(w, z, 2, -1) + z[3] * derivative(w, z, 3, -1) - L;
  EXPECT_LT(rel(balance_energy_J(k, z[0], z[1] + 0.05, z[2], z[3], 0.03), H), 1e-12);
}

TEST(BalanceMechanics, TheDriveTurnsWithTheBody) {
  // The drive's J_d = J - m r^2 / 2 enters the body's inertia and its
  // coupling to the wheels; the paper's model (the default) has none of it.
  EXPECT_EQ(inertia_split(paper_robot()).drive_kgm2, 0);
  RobotParams p = paper_robot();
  p.mechanics = BalanceMechanics::kDriveOnBody;
  const InertiaSplit split = inertia_split(p);
  EXPECT_NEAR(split.wheel_kgm2, 0.5 * 0.0295 * 0.041 * 0.041, 1e-15);
  EXPECT_NEAR(split.drive_kgm2, 0.00053 - split.wheel_kgm2, 1e-15);
  EXPECT_FALSE(split.wheel_from_file);
  const BalanceMassTerms k = balance_mass_terms(p);
  EXPECT_NEAR(k.tilt_inertia_kgm2, 0.002 + 0.462 * 0.06 * 0.06 + 2 * split.drive_kgm2, 1e-15);
  EXPECT_NEAR(k.drive_coupling_kg_m, 2 * split.drive_kgm2 / 0.041, 1e-15);
  // The same as the swing test's pendulum about the held axle.
  EXPECT_NEAR(k.tilt_inertia_kgm2, swing_inertia_kgm2(p), 1e-15);
  p.mechanics = BalanceMechanics::kPaper;
  EXPECT_EQ(inertia_split(p).drive_kgm2, 0);
  EXPECT_EQ(balance_mass_terms(p).drive_coupling_kg_m, 0);
  // The swing is measured: the drives turn against it in either model.
  EXPECT_NEAR(swing_inertia_kgm2(p), k.tilt_inertia_kgm2, 1e-15);
}

TEST(BalanceMechanics, AWheelInertiaFromTheFileSplitsJ) {
  RobotParams p = paper_robot();
  p.mechanics = BalanceMechanics::kDriveOnBody;
  p.wheel_inertia_kgm2 = 1e-4;
  const InertiaSplit split = inertia_split(p);
  EXPECT_TRUE(split.wheel_from_file);
  EXPECT_EQ(split.wheel_kgm2, 1e-4);
  EXPECT_NEAR(split.drive_kgm2, 0.00043, 1e-15);
  p.wheel_inertia_kgm2 = 0.001;  // more than the whole of J
  EXPECT_THROW(inertia_split(p), Error);
}

TEST(BalanceModel, IsThePlantsMechanicsLinearised) {
  // A and B against the plant's own accelerations, with eq. 26 for each
  // motor, by central differences about upright and still.
  for (BalanceMechanics mech : {BalanceMechanics::kDriveOnBody, BalanceMechanics::kPaper}) {
    RobotParams p = paper_robot();
    p.mechanics = mech;
    const BalanceModel model = balance_model(p);
    const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm, r = p.wheel_radius_m;
    auto accel = [&](const std::array<double, 4>& s, double v) {
      const double T = 2 * (K / R) * (v - K * (s[2] / r - s[3]));  // eqs. 22 and 26
      const BalanceAccel a = balance_accelerations(p, s[1], s[3], T);
      return std::array<double, 2>{a.x_ddot_m_s2, a.theta_ddot_rad_s2};
    };
    const double h = 1e-6;
    for (int j = 0; j < 5; ++j) {
      std::array<double, 4> up{}, down{};
      double vu = 0, vd = 0;
      if (j < 4) {
        up[j] = h;
        down[j] = -h;
      } else {
        vu = h;
        vd = -h;
      }
      const auto au = accel(up, vu), ad = accel(down, vd);
      for (int i = 0; i < 2; ++i) {
        const double want = (au[i] - ad[i]) / (2 * h);
        const double got = j < 4 ? model.A(2 + i, j) : model.B(2 + i);
        EXPECT_NEAR(got, want, 1e-6 * std::max(1.0, std::abs(want))) << i << "," << j;
      }
    }
  }
}

TEST(BalanceModel, ThePapersMechanicsIsItsEquations18And19) {
  RobotParams p = paper_robot();
  p.mechanics = BalanceMechanics::kPaper;
  const BalanceModel model = balance_model(p);
  const double M = p.body_mass_kg, I = p.body_inertia_kgm2, l = p.body_cg_distance_m;
  const double m = p.wheel_mass_kg, r = p.wheel_radius_m, K = p.torque_constant_Nm_per_A;
  const double R = p.resistance_ohm, J = p.motor_inertia_kgm2, g = p.gravity_m_s2;
  const Eigen::Vector4d s(0.1, 0.05, -0.3, 0.7);
  const double v = 3.5;
  const Eigen::Vector4d ds = model.A * s + model.B * v;
  const double xdd = ds(2), thdd = ds(3), xd = s(2), th = s(1), thd = s(3);
  EXPECT_NEAR(R / K * (J / r + r * m + r * M / 2) * xdd + R * r * M * l / (2 * K) * thdd +
                  K / r * xd - K * thd - v,
              0, 1e-12);
  EXPECT_NEAR((I + r * M * l + M * l * l) * thdd + 2 * (J / r + r * m + (r * M + l * M) / 2) * xdd -
                  M * g * l * th,
              0, 1e-12);
}

TEST(BalanceModel, TheDriveOnTheBodyHalvesTheMotorsKickOnTheBody) {
  // docs/theory.md's figures for the paper's robot, worked by hand from the
  // mass matrix: gravity's A42 falls from 90.77 to 58.3 s^-2 (the drives'
  // 2 J_d adds to the body's inertia and cancels most of its coupling to the
  // wheels, M l - 2 J_d / r), B4 from -3.735 to -1.61 rad/(V s^2) and B3 from
  // 0.2393 to 0.1537 m/(V s^2).
  RobotParams p = paper_robot();
  p.mechanics = BalanceMechanics::kDriveOnBody;
  const BalanceModel physical = balance_model(p);
  p.mechanics = BalanceMechanics::kPaper;
  const BalanceModel paper = balance_model(p);
  EXPECT_NEAR(paper.A(3, 1), 90.77, 0.01);
  EXPECT_NEAR(paper.B(3), -3.735, 0.001);
  EXPECT_NEAR(paper.B(2), 0.2393, 0.0001);
  EXPECT_NEAR(physical.A(3, 1), 58.3, 0.1);
  EXPECT_NEAR(physical.B(3), -1.61, 0.01);
  EXPECT_NEAR(physical.B(2), 0.1537, 0.0005);
}

}  // namespace balance_mechanics_test
}  // namespace boram
