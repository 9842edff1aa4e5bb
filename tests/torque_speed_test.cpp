// Torque-speed identification (section 6.2 of the BoRam paper, eq. 26): the
// per-step fits and the joint fit against simulated plants with known K, R,
// J and tau_f, and the paper's Table 3.
#include "core/torque_speed.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "core/error.hpp"
#include "core/torque_speed_synth.hpp"

namespace boram {
namespace torque_speed_test {

constexpr double kTwoPi = 6.283185307179586;

IdealMotor paper_motor() {
  IdealMotor m;
  m.torque_constant_Nm_per_A = 0.4199;  // Table 3, 31.37 kHz 33.3 %
  m.resistance_ohm = 119.1;
  m.inertia_kgm2 = 0.00053;  // Table 2
  m.friction_torque_Nm = 0.0019;
  return m;
}

std::vector<SynthStep> schedule(const std::vector<double>& duties, const IdealMotor& m,
                                double step_s = 3.0, double rest_s = 4.0) {
  std::vector<SynthStep> out;
  for (double d : duties) out.push_back({d, step_s, rest_s, m});
  return out;
}

TorqueSpeedRun run_of(const SynthTrace& t, double supply_V, int cpr, const IdealMotor& m,
                      const std::string& name = "sim.csv") {
  TorqueSpeedRun r;
  r.source = name;
  r.t_s = t.t_s;
  r.duty = t.duty;
  r.encoder_resolution_rad = kTwoPi / cpr;
  for (auto c : t.counts) r.angle_rad.push_back(static_cast<double>(c) * r.encoder_resolution_rad);
  r.supply_V = supply_V;
  r.pwm_hz = 31370;
  r.load_mass_kg = m.load_mass_kg;
  r.pulley_radius_m = m.pulley_radius_m;
  r.load_torque_sign = m.load_torque_sign;
  return r;
}

Mechanics mechanics_of(const IdealMotor& m) {
  Mechanics k;
  k.inertia_kgm2 = m.inertia_kgm2;
  k.friction_torque_Nm = m.friction_torque_Nm;
  k.gravity_m_s2 = m.gravity_m_s2;
  return k;
}

std::string error_of(const TorqueSpeedRun& r, const Mechanics& m,
                     const TorqueSpeedOptions& o = {}) {
  try {
    fit_torque_speed(r, m, o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// The generator against an independent numerical integration of the ODE
// (RK4 on J_eff w_dot = (K/R) v - (K^2/R) w - tau_f sgn(w) + tau_g).
TEST(TorqueSpeedSynth, MatchesNumericalIntegrationOfTheOde) {
  IdealMotor m = paper_motor();
  m.load_mass_kg = 0.02;
  m.pulley_radius_m = 0.0293;
  const double supply = 9.0, duty = 0.778, dt = 1e-4;
  SynthTrace t = synthesize_torque_speed(schedule({duty}, m, 2.0, 0.0), supply, 0.01, 4096, 0.5);
  const double b = m.torque_constant_Nm_per_A * m.torque_constant_Nm_per_A / m.resistance_ohm;
  const double J = m.inertia_kgm2 + m.load_mass_kg * m.pulley_radius_m * m.pulley_radius_m;
  const double drive = m.torque_constant_Nm_per_A * duty * supply / m.resistance_ohm -
                       m.load_mass_kg * m.gravity_m_s2 * m.pulley_radius_m;
  auto f = [&](double w) { return (drive - b * w - m.friction_torque_Nm) / J; };
  double theta = 0, w = 0;
  std::size_t checked = 0;
  for (int k = 0; k < 20000; ++k) {
    double t_s = 0.5 + k * dt;
    std::size_t row = static_cast<std::size_t>(std::lround(t_s / 0.01));
    if (std::abs(static_cast<double>(row) * 0.01 - t_s) < 1e-9) {
      EXPECT_NEAR(t.angle_rad[row], theta, 1e-8) << t_s;
      ++checked;
    }
    double k1 = f(w), k2 = f(w + 0.5 * dt * k1), k3 = f(w + 0.5 * dt * k2), k4 = f(w + dt * k3);
    double l1 = w, l2 = w + 0.5 * dt * k1, l3 = w + 0.5 * dt * k2, l4 = w + dt * k3;
    w += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    theta += dt / 6 * (l1 + 2 * l2 + 2 * l3 + l4);
  }
  EXPECT_GT(checked, 150u);
}

// Table 3 of the paper: each row's K and R imply a line (slope -K^2/R,
// intercept K v / R at v = duty * 9 V); eq. 26 read backwards gives them back.
TEST(TorqueSpeed, PaperTable3ComesBackFromItsLines) {
  struct Row {
    double duty, K, R;
  } rows[] = {{0.556, 0.730, 272.6}, {1.0, 1.0636, 290.1}, {0.333, 0.4199, 119.1}};
  for (const Row& r : rows) {
    double v = r.duty * 9.0;
    MotorConstants k = constants_from_line(-r.K * r.K / r.R, r.K * v / r.R, v);
    EXPECT_NEAR(k.K_Nm_per_A, r.K, 1e-12);
    EXPECT_NEAR(k.R_ohm, r.R, 1e-9);
  }
}

TEST(TorqueSpeed, FindsStepsWhateverTheirNumberOrderSignAndLength) {
  std::vector<double> duty = {0, 0, 0.5, 0.5, 0.5, 0, -0.3, -0.3, 1.0, 1.0, 1.0, 1.0, 0};
  auto steps = find_duty_steps(duty);
  ASSERT_EQ(steps.size(), 3u);
  EXPECT_EQ(steps[0].first, 2u);
  EXPECT_EQ(steps[0].end, 5u);
  EXPECT_DOUBLE_EQ(steps[1].duty, -0.3);
  EXPECT_EQ(steps[1].end, 8u);
  EXPECT_EQ(steps[2].first, 8u);
  EXPECT_EQ(steps[2].end, 12u);
  EXPECT_TRUE(find_duty_steps({0, 0, 0}).empty());
}

struct Case {
  std::vector<double> duties;
  double supply_V;
  int cpr;
  double period_s;
  double load_kg;
};

// gtest prints the case by this, not as a byte dump.
void PrintTo(const Case& c, std::ostream* os) {
  *os << "duties";
  for (double d : c.duties) *os << " " << d;
  *os << ", " << c.supply_V << " V, " << c.cpr << " CPR, " << c.period_s << " s, load " << c.load_kg
      << " kg";
}

class SimulatedRuns : public ::testing::TestWithParam<Case> {};

TEST_P(SimulatedRuns, EveryCurveGivesKAndRWithinOnePercent) {
  const Case& c = GetParam();
  IdealMotor m = paper_motor();
  if (c.load_kg > 0) {
    m.load_mass_kg = c.load_kg;
    m.pulley_radius_m = 0.0293;
  }
  SynthTrace t = synthesize_torque_speed(schedule(c.duties, m), c.supply_V, c.period_s, c.cpr, 1.0,
                                         0.37 * kTwoPi / c.cpr);
  TorqueSpeedFit fit = fit_torque_speed(run_of(t, c.supply_V, c.cpr, m), mechanics_of(m));
  ASSERT_EQ(fit.curves.size(), c.duties.size());
  for (std::size_t i = 0; i < fit.curves.size(); ++i) {
    const TorqueSpeedCurve& k = fit.curves[i];
    SCOPED_TRACE(::testing::Message() << "duty " << k.duty);
    EXPECT_NEAR(k.duty, c.duties[i], 1e-12);
    EXPECT_NEAR(k.voltage_V, c.duties[i] * c.supply_V, 1e-9);
    EXPECT_NEAR(k.K_Nm_per_A, m.torque_constant_Nm_per_A, 0.01 * m.torque_constant_Nm_per_A);
    EXPECT_NEAR(k.R_ohm, m.resistance_ohm, 0.01 * m.resistance_ohm);
    double b = m.torque_constant_Nm_per_A * m.torque_constant_Nm_per_A / m.resistance_ohm;
    EXPECT_NEAR(k.slope_Nm_s_per_rad, -b, 0.02 * b);
    double T = (m.inertia_kgm2 + m.load_mass_kg * 0.0293 * 0.0293) / b;
    EXPECT_NEAR(k.time_constant_s, T, 0.02 * T);
    // The reported uncertainty is that of the data: positive, and the error
    // within a few standard deviations (quantisation noise is not white).
    EXPECT_GT(k.K_Nm_per_A_stddev, 0);
    EXPECT_GT(k.R_ohm_stddev, 0);
    EXPECT_LT(std::abs(k.K_Nm_per_A - m.torque_constant_Nm_per_A), 10 * k.K_Nm_per_A_stddev + 1e-4);
    // Quantisation alone: the residual is about one count / sqrt(12).
    EXPECT_LT(k.rmse_rad, 0.6 * kTwoPi / c.cpr);
  }
  EXPECT_TRUE(fit.warnings.empty());
}

INSTANTIATE_TEST_SUITE_P(
    Duties, SimulatedRuns,
    ::testing::Values(Case{{0.333, 0.556, 0.778, 1.0}, 9.0, 128, 0.002, 0},  // the paper's run
                      Case{{1.0, 0.333, 0.778}, 9.0, 64, 0.02, 0},           // coarse, slow
                      Case{{0.5, -0.5, -1.0, 0.8}, 7.2, 1024, 0.005, 0},     // both signs
                      Case{{0.6, 0.9}, 12.0, 256, 0.002, 0},                 // another supply
                      Case{{0.778, 1.0, -0.8}, 9.0, 512, 0.002, 0.02}),      // a hanging load
    [](const ::testing::TestParamInfo<Case>& p) {
      const Case& c = p.param;
      return "cpr" + std::to_string(c.cpr) + "_" + std::to_string(std::lround(1 / c.period_s)) +
             "Hz_" + std::to_string(std::lround(c.supply_V * 10)) + "dV" +
             (c.load_kg > 0 ? "_loaded" : "") + "_" + std::to_string(p.index);
    });

// Curves that disagree are named, with the drive as the likely cause, only
// when they lie beyond both bounds: 5 combined standard deviations and a 3 %
// spread (the ideal motors of SimulatedRuns, within both, give no warning).
TEST(TorqueSpeed, CurvesThatDisagreeBeyondTheirUncertaintiesAreNamed) {
  auto curve = [](double K, double K_sd, double R, double R_sd) {
    TorqueSpeedCurve c;
    c.K_Nm_per_A = K;
    c.K_Nm_per_A_stddev = K_sd;
    c.R_ohm = R;
    c.R_ohm_stddev = R_sd;
    return c;
  };
  // K 10 % apart at 10 standard deviations: named.
  const auto far = curves_disagreement({curve(1.0, 0.007, 200, 1), curve(1.1, 0.007, 200, 1)}, "a");
  ASSERT_TRUE(far.has_value());
  EXPECT_NE(far->find("a: the 2 curves disagree"), std::string::npos) << *far;
  EXPECT_NE(far->find("K 1 to 1.1 N m/A"), std::string::npos) << *far;
  EXPECT_NE(far->find("boram fit motor"), std::string::npos) << *far;
  // R 40 % apart: named too.
  EXPECT_TRUE(curves_disagreement({curve(1.0, 0.01, 200, 2), curve(1.0, 0.01, 280, 2)}, "a"));
  // 10 standard deviations but 1 %: within the spread bound.
  EXPECT_FALSE(curves_disagreement({curve(1.0, 0.0007, 200, 1), curve(1.01, 0.0007, 200, 1)}, "a"));
  // 10 % but 2 standard deviations: within the uncertainty.
  EXPECT_FALSE(curves_disagreement({curve(1.0, 0.035, 200, 1), curve(1.1, 0.035, 200, 1)}, "a"));
  EXPECT_FALSE(curves_disagreement({curve(1.0, 0.01, 200, 1)}, "a"));
}

TEST(TorqueSpeed, ReferenceIsTheSmallestSlopeUnlessADutyIsGiven) {
  std::vector<TorqueSpeedCurve> curves(3);
  curves[0].duty = 0.333;
  curves[0].slope_Nm_s_per_rad = -0.002;
  curves[1].duty = 0.556;
  curves[1].slope_Nm_s_per_rad = -0.0012;
  curves[2].duty = 1.0;
  curves[2].slope_Nm_s_per_rad = -0.003;
  EXPECT_EQ(reference_curve(curves), 1u);
  EXPECT_EQ(reference_curve(curves, 1.0), 2u);
  EXPECT_THROW(reference_curve(curves, 0.7), Error);
  // Spread: population standard deviation over |mean|.
  double mean = -(0.002 + 0.0012 + 0.003) / 3;
  double var =
      (std::pow(-0.002 - mean, 2) + std::pow(-0.0012 - mean, 2) + std::pow(-0.003 - mean, 2)) / 3;
  EXPECT_NEAR(slope_spread(curves), std::sqrt(var) / std::abs(mean), 1e-12);
}

TEST(TorqueSpeed, RefusesWhatItCannotFit) {
  IdealMotor m = paper_motor();
  Mechanics k = mechanics_of(m);
  SynthTrace t = synthesize_torque_speed(schedule({0.5, 0.8}, m), 9.0, 0.002, 128, 1.0);
  TorqueSpeedRun good = run_of(t, 9.0, 128, m);
  ASSERT_EQ(error_of(good, k), "");

  TorqueSpeedRun none = good;
  std::fill(none.duty.begin(), none.duty.end(), 0.0);
  EXPECT_NE(error_of(none, k).find("sim.csv: no step found"), std::string::npos);

  // No rest between steps: the second starts while the wheel turns.
  SynthTrace back_to_back =
      synthesize_torque_speed(schedule({0.5, 0.8}, m, 3.0, 0.0), 9.0, 0.002, 128, 1.0);
  EXPECT_NE(error_of(run_of(back_to_back, 9.0, 128, m), k).find("does not start from rest"),
            std::string::npos);

  SynthTrace short_step = synthesize_torque_speed(schedule({0.5}, m, 0.01), 9.0, 0.002, 128, 1.0);
  EXPECT_NE(error_of(run_of(short_step, 9.0, 128, m), k).find("too short a step"),
            std::string::npos);
  SynthTrace spin_up_only = synthesize_torque_speed(schedule({0.5}, m, 0.25), 9.0, 0.002, 128, 1.0);
  EXPECT_NE(error_of(run_of(spin_up_only, 9.0, 128, m), k).find("for a fitted time constant of"),
            std::string::npos);

  // Duty too low to overcome friction: (K/R) v < tau_f. Alone, refused; with
  // a step that turns the wheel, a step inside the dead band, not a curve.
  SynthTrace stuck = synthesize_torque_speed(schedule({0.05}, m), 9.0, 0.002, 128, 1.0);
  EXPECT_NE(
      error_of(run_of(stuck, 9.0, 128, m), k).find("the motor never moves: none of its 1 step"),
      std::string::npos);
  SynthTrace stuck_then_turning =
      synthesize_torque_speed(schedule({0.05, 0.5}, m), 9.0, 0.002, 128, 1.0);
  const TorqueSpeedFit with_dead_band =
      fit_torque_speed(run_of(stuck_then_turning, 9.0, 128, m), k);
  ASSERT_EQ(with_dead_band.curves.size(), 1u);
  ASSERT_EQ(with_dead_band.dead_band_steps.size(), 1u);
  EXPECT_NEAR(with_dead_band.curves[0].K_Nm_per_A, 0.4199, 0.004);
  EXPECT_NEAR(with_dead_band.curves[0].R_ohm, 119.1, 1.2);
  EXPECT_NEAR(with_dead_band.dead_band_steps[0].duty, 0.05, 1e-12);
  EXPECT_EQ(with_dead_band.dead_band_steps[0].moved_counts, 0);
  EXPECT_TRUE(with_dead_band.warnings.empty());  // K v / R = 0.0016 N m < tau_f
  // Told a friction too small, eq. 26 says the wheel should have turned.
  Mechanics low_friction = k;
  low_friction.friction_torque_Nm = 0.001;
  const TorqueSpeedFit told =
      fit_torque_speed(run_of(stuck_then_turning, 9.0, 128, m), low_friction);
  ASSERT_EQ(told.warnings.size(), 1u);
  EXPECT_NE(told.warnings[0].find("step 1 at t = 1.000 s (duty 0.050): inside the dead band"),
            std::string::npos)
      << told.warnings[0];

  // The encoder counts backwards: K would be negative.
  TorqueSpeedRun reversed = good;
  for (double& a : reversed.angle_rad) a = -a;
  EXPECT_NE(error_of(reversed, k).find("non-physical result"), std::string::npos);

  // A solve cut short: refused, not reported.
  TorqueSpeedOptions one_iteration;
  one_iteration.max_iterations = 1;
  const std::string cut = error_of(good, k, one_iteration);
  EXPECT_NE(cut.find("the fit did not converge after 1 iterations (Maximum number of iterations"),
            std::string::npos)
      << cut;

  Mechanics no_J = k;
  no_J.inertia_kgm2 = 0;
  EXPECT_NE(error_of(good, no_J).find("the inertia J must be positive"), std::string::npos);
  TorqueSpeedRun no_supply = good;
  no_supply.supply_V = 0;
  EXPECT_NE(error_of(no_supply, k).find("supply voltage"), std::string::npos);
}

// The rows of `t` from row `first` on, as a log that begins there.
SynthTrace from_row(const SynthTrace& t, std::size_t first) {
  SynthTrace out;
  for (std::size_t i = first; i < t.t_s.size(); ++i) {
    out.t_s.push_back(t.t_s[i] - t.t_s[first]);
    out.duty.push_back(t.duty[i]);
    out.angle_rad.push_back(t.angle_rad[i]);
    out.counts.push_back(t.counts[i]);
  }
  return out;
}

// A log that begins with its first step shows no rest before it: the step's
// own rows must show that the wheel started still.
TEST(TorqueSpeed, AStepAtTheLogsFirstRowMustStartFromRest) {
  IdealMotor m = paper_motor();
  Mechanics k = mechanics_of(m);
  for (int cpr : {128, 360}) {
    for (double phase_rad : {0.0, 0.02, 0.035}) {
      for (double duty : {0.3, 0.8}) {
        SCOPED_TRACE(::testing::Message()
                     << cpr << " counts, phase " << phase_rad << ", duty " << duty);
        // From rest at row 0, whatever the encoder's phase: accepted.
        SynthTrace t =
            synthesize_torque_speed(schedule({duty}, m), 9.0, 0.002, cpr, 0.0, phase_rad);
        EXPECT_EQ(error_of(run_of(t, 9.0, cpr, m), k), "");
        // The capture began 100 ms into the spin-up, at a quarter of the final
        // speed.
        const std::string late = error_of(run_of(from_row(t, 50), 9.0, cpr, m), k);
        EXPECT_NE(late.find("step 1 at t = 0.000 s"), std::string::npos) << late;
        EXPECT_NE(late.find("does not start from rest: the log begins"), std::string::npos) << late;
      }
    }
  }
  // The wheel still turning from a step before the log begins: faster than
  // the new step's final speed, slower, and the other way.
  for (const auto& [before, after] :
       std::vector<std::pair<double, double>>{{0.8, 0.3}, {0.5, 0.8}, {-0.5, 0.5}}) {
    std::vector<SynthStep> s = {{before, 3.0, 0.0, m}, {after, 3.0, 4.0, m}};
    SynthTrace t = from_row(synthesize_torque_speed(s, 9.0, 0.002, 128, 0.0), 1500);
    const std::string coasting = error_of(run_of(t, 9.0, 128, m), k);
    EXPECT_NE(coasting.find("show the wheel already turning at"), std::string::npos)
        << before << " then " << after << ": " << coasting;
  }
  // Captured from 50 ms to 2.4 s into a step (from 13 % to all of its final
  // speed): refused, whichever check sees it (the rows' initial speed, a
  // spin-up that began before the log, or no spin-up left to measure).
  SynthTrace whole = synthesize_torque_speed(schedule({0.5}, m), 9.0, 0.002, 128, 0.0);
  for (std::size_t row : {25, 100, 250, 400, 500, 550, 650, 800, 1200}) {
    const std::string late = error_of(run_of(from_row(whole, row), 9.0, 128, m), k);
    EXPECT_TRUE(late.find("does not start from rest") != std::string::npos ||
                late.find("the spin-up cannot be resolved") != std::string::npos)
        << "from row " << row << ": " << late;
  }
  EXPECT_NE(error_of(run_of(from_row(whole, 650), 9.0, 128, m), k)
                .find("the wheel was most likely already turning when the step began"),
            std::string::npos);
  // A motor whose spin-up is over within two counts of a 64-count encoder.
  IdealMotor light = m;
  light.inertia_kgm2 = m.inertia_kgm2 / 30;
  SynthTrace fast = synthesize_torque_speed(schedule({0.8}, light), 9.0, 0.002, 64, 1.0);
  const std::string coarse = error_of(run_of(fast, 9.0, 64, light), mechanics_of(light));
  EXPECT_NE(coarse.find("the spin-up cannot be resolved"), std::string::npos) << coarse;
  // The same motor on a 4096-count encoder is measured.
  SynthTrace fine = synthesize_torque_speed(schedule({0.8}, light), 9.0, 0.002, 4096, 1.0);
  EXPECT_EQ(error_of(run_of(fine, 9.0, 4096, light), mechanics_of(light)), "");
}

TEST(TorqueSpeed, UnknownStartDelayIsFitted) {
  IdealMotor m = paper_motor();
  SynthTrace t = synthesize_torque_speed(schedule({0.6}, m), 9.0, 0.002, 256, 1.0);
  // The firmware logs the new duty 3 samples before the bridge applies it.
  for (std::size_t i = 0; i + 3 < t.duty.size(); ++i) t.duty[i] = t.duty[i + 3];
  TorqueSpeedFit fit = fit_torque_speed(run_of(t, 9.0, 256, m), mechanics_of(m));
  ASSERT_EQ(fit.curves.size(), 1u);
  EXPECT_NEAR(fit.curves[0].start_offset_s, 0.006, 0.001);
  EXPECT_NEAR(fit.curves[0].K_Nm_per_A, 0.4199, 0.004);
  EXPECT_NEAR(fit.curves[0].R_ohm, 119.1, 1.2);
}

DropWeightRun drop_run(const IdealMotor& m, int cpr, double period_s) {
  SynthTrace t = synthesize_drop_weight(m, 0.5, 1.0, 6.0, period_s, cpr);
  DropWeightRun r;
  r.source = "drop.csv";
  r.t_s = t.t_s;
  r.counts = t.counts;
  r.encoder_cpr = cpr;
  r.load_mass_kg = m.load_mass_kg;
  r.pulley_radius_m = m.pulley_radius_m;
  return r;
}

TEST(TorqueSpeedJoint, RecoversAllFourWithinOnePercent) {
  IdealMotor m = paper_motor();
  IdealMotor w = m;
  w.load_mass_kg = 0.059;  // Table 2's weight and pulley
  w.pulley_radius_m = 0.0293;
  std::vector<DropWeightRun> drops{drop_run(w, 256, 0.002)};
  SynthTrace t =
      synthesize_torque_speed(schedule({0.333, 0.556, 0.778, 1.0}, m), 9.0, 0.002, 256, 1.0);
  std::vector<TorqueSpeedRun> runs{run_of(t, 9.0, 256, m)};
  JointFit fit = fit_joint(drops, runs, Mechanics{});  // J, tau_f estimated from the drop
  const double truth[4] = {m.inertia_kgm2, m.friction_torque_Nm, m.torque_constant_Nm_per_A,
                           m.resistance_ohm};
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(fit.values(i), truth[i], 0.01 * truth[i]) << i;
    EXPECT_GT(fit.covariance(i, i), 0) << i;
  }
  EXPECT_TRUE(fit.covariance.isApprox(fit.covariance.transpose()));
  EXPECT_EQ(fit.curves.size(), 4u);
  EXPECT_LT(fit.rmse_rad, kTwoPi / 256);
}

TEST(TorqueSpeedJoint, ALoadedRunAloneFixesTheScale) {
  IdealMotor m = paper_motor();
  IdealMotor loaded = m;
  loaded.load_mass_kg = 0.02;
  loaded.pulley_radius_m = 0.0293;
  SynthTrace a = synthesize_torque_speed(schedule({0.333, 0.556, 1.0}, m), 9.0, 0.002, 1024, 1.0);
  SynthTrace b = synthesize_torque_speed(schedule({0.778, 1.0}, loaded), 9.0, 0.002, 1024, 1.0);
  std::vector<TorqueSpeedRun> runs{run_of(a, 9.0, 1024, m, "free.csv"),
                                   run_of(b, 9.0, 1024, loaded, "loaded.csv")};
  Mechanics start;
  start.inertia_kgm2 = 0.0006;  // a rough guess
  start.friction_torque_Nm = 0.0015;
  JointFit fit = fit_joint({}, runs, start);
  const double truth[4] = {m.inertia_kgm2, m.friction_torque_Nm, m.torque_constant_Nm_per_A,
                           m.resistance_ohm};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(fit.values(i), truth[i], 0.01 * truth[i]) << i;
  // Without a load or a drop, the scale is not identifiable: refused.
  EXPECT_THROW(fit_joint({}, {runs[0]}, start), Error);
}

}  // namespace torque_speed_test
}  // namespace boram
