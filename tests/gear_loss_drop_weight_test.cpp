// Drop-weight runs with two masses through a lossy gear (simulation.
// gear_efficiency, docs/drop-weight.md "Two masses: the gear's efficiency"):
// the plant's accelerations depend on J_r, tau_f and eta only through the
// wheel-side equivalents J_w + J_r / eta and tau_f / eta, whatever the mass,
// so no set of drop-weight runs separates eta. These tests pin that down: the
// Jacobian of the accelerations is of rank 2, a lossless plant with the
// equivalents gives the same encoder counts, and each mass's fit finds the
// same (equivalent) J and tau_f, within its standard deviations.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_runner.hpp"
#include "core/drop_weight.hpp"
#include "core/drop_weight_synth.hpp"
#include "core/plant.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace gear_loss_drop_weight_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

struct Hardware {
  RobotParams robot;
  SimulationParams sim;
};

Hardware bundled_hardware() {
  const ParamSet p = ParamSet::load({source_path("datasets/boram-paper/sim-hardware.toml")});
  return {robot_params(p), simulation_params(p)};
}

double wheel_inertia(const RobotParams& r) {
  return 0.5 * r.wheel_mass_kg * r.wheel_radius_m * r.wheel_radius_m;
}

// The plant's drop-weight accelerations (PlantGearEfficiency.*):
//   a1 = (m g r_p - tau_f / eta) / (J_w + m r_p^2 + J_r / eta)
//   a2 = -tau_f / (J_r + eta J_w)
struct Accelerations {
  double a1, a2;
};
Accelerations accelerations(double J_r, double tau_f, double eta, double J_w, double m, double r_p,
                            double g) {
  return {(m * g * r_p - tau_f / eta) / (J_w + m * r_p * r_p + J_r / eta),
          -tau_f / (J_r + eta * J_w)};
}

Apparatus drop_weight(double mass_kg) { return testing::paper_drop_weight_rig(mass_kg); }

// Scaling (J_r, tau_f, eta) by any k > 0 leaves every a1 and a2 unchanged
// (multiply the numerators and denominators by eta): the Jacobian of
// [a1(m_1), ..., a1(m_n), a2] with respect to (J_r, tau_f, eta) has the null
// vector (J_r, tau_f, eta) for every set of masses.
TEST(GearLossDropWeight, AccelerationsSeeOnlyTheWheelSideEquivalents) {
  const double J_w = 0.5 * 0.0295 * 0.041 * 0.041, J_r = 0.00053 - J_w, tau_f = 0.0019;
  const double r_p = 0.0293, g = 9.81;
  const double masses[] = {0.059, 0.118, 0.3};
  for (double eta : {0.85, 1.0}) {
    Eigen::Matrix<double, 4, 3> jac;
    const Eigen::Vector3d x(J_r, tau_f, eta);
    auto values = [&](const Eigen::Vector3d& p) {
      Eigen::Vector4d v;
      for (int i = 0; i < 3; ++i) v[i] = accelerations(p[0], p[1], p[2], J_w, masses[i], r_p, g).a1;
      v[3] = accelerations(p[0], p[1], p[2], J_w, masses[0], r_p, g).a2;
      return v;
    };
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6 * x[k];
      Eigen::Vector3d up = x, down = x;
      up[k] += h;
      down[k] -= h;
      jac.col(k) = (values(up) - values(down)) / (2 * h);
    }
    // Columns scaled to relative changes: d a / d ln p.
    const Eigen::Matrix<double, 4, 3> rel = jac * x.asDiagonal();
    const Eigen::JacobiSVD<Eigen::Matrix<double, 4, 3>> svd(rel);
    EXPECT_LT(svd.singularValues()[2], 1e-7 * svd.singularValues()[0]) << eta;
    EXPECT_LT((jac * x).norm(), 1e-7 * rel.norm()) << eta;
    // The same accelerations from the lossless equivalents.
    for (double m : masses) {
      const Accelerations lossy = accelerations(J_r, tau_f, eta, J_w, m, r_p, g);
      const Accelerations plain = accelerations(J_r / eta, tau_f / eta, 1.0, J_w, m, r_p, g);
      EXPECT_NEAR(lossy.a1 / plain.a1, 1, 1e-12);
      EXPECT_NEAR(lossy.a2 / plain.a2, 1, 1e-12);
    }
  }
}

// The simulated plant: a gear at eta = 0.85 and a lossless one with
// J = J_w + J_r / eta, tau_f / eta give the same encoder counts, for both
// masses, to within one count (likely where the plant fades eta in, over the
// friction's smoothing near rest).
TEST(GearLossDropWeight, ALosslessPlantWithTheEquivalentsGivesTheSameCounts) {
  Hardware lossy = bundled_hardware();
  lossy.sim.sensors.sample_jitter_s = 0;
  lossy.sim.gear_efficiency = 0.85;
  const double J_w = wheel_inertia(lossy.robot);
  Hardware plain = lossy;
  plain.sim.gear_efficiency = 1;
  plain.robot.motor_inertia_kgm2 = J_w + (lossy.robot.motor_inertia_kgm2 - J_w) / 0.85;
  plain.robot.friction_torque_Nm = lossy.robot.friction_torque_Nm / 0.85;
  for (double m : {0.059, 0.118}) {
    const SyntheticEncoder a = plant_drop_weight_encoder(lossy.robot, lossy.sim, drop_weight(m),
                                                         DriveInput::disconnected(), 1.0, 15, 500);
    const SyntheticEncoder b = plant_drop_weight_encoder(plain.robot, plain.sim, drop_weight(m),
                                                         DriveInput::disconnected(), 1.0, 15, 500);
    ASSERT_EQ(a.counts.size(), b.counts.size());
    std::int64_t worst = 0;
    for (std::size_t i = 0; i < a.counts.size(); ++i) {
      worst = std::max(worst, std::abs(a.counts[i] - b.counts[i]));
    }
    std::printf("m %.3f kg: %lld counts turned, largest difference %lld counts\n", m,
                static_cast<long long>(a.counts.back()), static_cast<long long>(worst));
    EXPECT_LE(worst, 1) << m;
    EXPECT_GT(a.counts.back(), 1000) << m;
  }
}

// `boram synth` of experiments/drop-weight.toml (0.059 kg) and
// experiments/drop-weight-heavy.toml (0.118 kg) on the bundled hardware with
// simulation.gear_efficiency = 0.85 (and = 1), then `boram fit drop-weight` of
// each: the two masses' J agree within their combined 2 sigma, and both are
// the wheel-side equivalent J_w + J_r / eta (tau_f / eta), not J and tau_f.
// The heavier weight gives a usable run: no refusal, no braking warning.
TEST(GearLossDropWeight, TwoMassesFitTheSameEquivalentJ) {
  TempDir dir;
  const std::string hardware = read_text(source_path("datasets/boram-paper/sim-hardware.toml"));
  const Hardware truth = bundled_hardware();
  const double J = truth.robot.motor_inertia_kgm2, tau_f = truth.robot.friction_torque_Nm;
  const double J_w = wheel_inertia(truth.robot);
  for (double eta : {0.85, 1.0}) {
    const std::string plant = dir.file("plant.toml");
    // [simulation] is the file's last table.
    write_text(plant, hardware + "gear_efficiency = " + std::to_string(eta) + "\n");
    const double J_eq = J_w + (J - J_w) / eta, tau_eq = tau_f / eta;
    double J_fit[2], J_sd[2];
    int k = 0;
    for (const char* experiment : {"drop-weight.toml", "drop-weight-heavy.toml"}) {
      const std::string log = dir.file(std::string("run-") + std::to_string(k) + ".csv");
      auto s = run_boram({"synth", source_path(std::string("experiments/") + experiment), "--plant",
                          plant, "-o", log});
      ASSERT_EQ(s.exit_code, 0) << s.err;
      auto r = run_boram({"fit", "drop-weight", log, "--json"});
      ASSERT_EQ(r.exit_code, 0) << r.err;
      EXPECT_EQ(r.err.find("warning"), std::string::npos) << experiment << ": " << r.err;
      const nlohmann::json j = nlohmann::json::parse(r.out);
      J_fit[k] = j["J_kgm2"].get<double>();
      J_sd[k] = j["J_kgm2_stddev"].get<double>();
      const double tf = j["tau_f_Nm"].get<double>(), tf_sd = j["tau_f_Nm_stddev"].get<double>();
      std::printf(
          "eta %.2f, %s: J %.6g +- %.2g (%+.2f %% of J_w + J_r/eta, %+.2f %% of J), tau_f %.5g "
          "+- %.2g (%+.2f %% of tau_f/eta, %+.2f %% of tau_f)\n",
          eta, experiment, J_fit[k], J_sd[k], 100 * (J_fit[k] / J_eq - 1), 100 * (J_fit[k] / J - 1),
          tf, tf_sd, 100 * (tf / tau_eq - 1), 100 * (tf / tau_f - 1));
      EXPECT_NEAR(J_fit[k] / J_eq, 1, 0.01) << experiment;
      EXPECT_NEAR(tf / tau_eq, 1, 0.01) << experiment;
      ++k;
    }
    const double combined = std::hypot(J_sd[0], J_sd[1]);
    std::printf("eta %.2f: the two masses' J differ by %.2g = %.2f combined sigma\n", eta,
                J_fit[1] - J_fit[0], (J_fit[1] - J_fit[0]) / combined);
    EXPECT_LT(std::abs(J_fit[1] - J_fit[0]), 2 * combined) << eta;
  }
}

}  // namespace gear_loss_drop_weight_test
}  // namespace boram
