// boram servo (core/servo.hpp): the paper's motor position servo against an
// independent simulation of the discrete loop (the plant's zero-order-hold
// transfer function in closed form, the controller as its own difference
// equation), the closed loop's characteristic polynomial, and designs checked
// on the nonlinear loop by the command itself.
#include "core/servo.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <tuple>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "onboard/boram_servo.h"

namespace boram {
namespace servo_test {

using testing::run_boram;
using testing::source_path;

const std::string kRobot = "datasets/boram-paper/robot.toml";

nlohmann::json servo_json(const std::vector<std::string>& extra) {
  std::vector<std::string> args = {"servo", source_path(kRobot), "--json"};
  args.insert(args.end(), extra.begin(), extra.end());
  const auto r = run_boram(args);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out.empty() ? "{}" : r.out);
}

// The paper's robot.toml motor: J theta_dd = (K/R) u - (K^2/R) theta_d.
struct Motor {
  double K = 0.4199, R = 119.1, J = 0.00053;
  double a() const { return K * K / R / J; }
  double g() const { return K / (R * J); }
};

TEST(Servo, ThePapersControllerAsADifferenceEquation) {
  // C(z) = 7.2686 (z + 0.9733)(z - 0.9038) / ((z - 0.71)(z + 0.98)).
  const DifferenceEquation d = difference_equation({7.2686, {-0.9733, 0.9038}, {0.71, -0.98}});
  ASSERT_EQ(d.b.size(), 3u);
  ASSERT_EQ(d.a.size(), 3u);
  EXPECT_NEAR(d.b[0], 7.2686, 1e-12);
  EXPECT_NEAR(d.b[1], 7.2686 * (0.9733 - 0.9038), 1e-12);
  EXPECT_NEAR(d.b[2], -7.2686 * 0.9733 * 0.9038, 1e-12);
  EXPECT_NEAR(d.a[1], -0.71 + 0.98, 1e-12);
  EXPECT_NEAR(d.a[2], -0.71 * 0.98, 1e-12);
  // A pole without a zero: u_k = g e_{k-1} + p u_{k-1}.
  const DifferenceEquation lag = difference_equation({3, {}, {0.5}});
  EXPECT_EQ(lag.b, (std::vector<double>{0, 3}));
  EXPECT_EQ(lag.a, (std::vector<double>{1, -0.5}));
  EXPECT_THROW(difference_equation({1, {0.5}, {}}), Error);
}

// The loop simulated independently: P(z) = theta / u, the zero-order hold of
// g / (s (s + a)), in closed form,
//   P(z) = (g / a^2) ((aT - 1 + E) z + (1 - E - aT E)) / ((z - 1)(z - E)),  E = e^(-aT),
// as its own difference equation, and the controller as another.
std::vector<double> independent_step(const Motor& m, double T, double step,
                                     const DifferenceEquation& c, int samples) {
  const double a = m.a(), g = m.g(), E = std::exp(-a * T);
  const double n1 = g / (a * a) * (a * T - 1 + E), n2 = g / (a * a) * (1 - E - a * T * E);
  // theta_k = (1 + E) theta_{k-1} - E theta_{k-2} + n1 u_{k-1} + n2 u_{k-2}
  std::vector<double> th(static_cast<std::size_t>(samples), 0), u(th.size(), 0), e(th.size(), 0);
  for (std::size_t k = 0; k < th.size(); ++k) {
    if (k >= 1) th[k] += (1 + E) * th[k - 1] + n1 * u[k - 1];
    if (k >= 2) th[k] += -E * th[k - 2] + n2 * u[k - 2];
    e[k] = step - th[k];
    for (std::size_t j = 0; j < c.b.size() && j <= k; ++j) u[k] += c.b[j] * e[k - j];
    for (std::size_t j = 1; j < c.a.size() && j <= k; ++j) u[k] -= c.a[j] * u[k - j];
  }
  return th;
}

TEST(Servo, TheLinearStepIsTheIndependentSimulationsStep) {
  const Motor m;
  const double T = 0.02, step = kPi / 2;
  for (const std::vector<std::string>& c :
       {std::vector<std::string>{"--controller", "p:2"},
        std::vector<std::string>{"--controller", "zpk:7.2686:-0.9733,0.9038:0.71,-0.98"}}) {
    const auto j = servo_json({c[0], c[1], "--linear"});
    ServoController sc{j["controller"]["gain"].get<double>(),
                       j["controller"]["zeros"].get<std::vector<double>>(),
                       j["controller"]["poles"].get<std::vector<double>>()};
    const std::vector<double> th = independent_step(m, T, step, difference_equation(sc), 251);
    // Its metrics, computed here.
    double peak = 0;
    for (double v : th) peak = std::max(peak, v);
    const double overshoot = std::max(0.0, 100 * (peak / step - 1));
    auto crossing = [&](double level) {
      for (std::size_t k = 1; k < th.size(); ++k) {
        if (th[k - 1] < level * step && th[k] >= level * step) {
          return T *
                 (static_cast<double>(k - 1) + (level * step - th[k - 1]) / (th[k] - th[k - 1]));
        }
      }
      return -1.0;
    };
    std::size_t last_out = 0;
    for (std::size_t k = 0; k < th.size(); ++k) {
      if (std::abs(th[k] - step) > 0.02 * step) last_out = k;
    }
    EXPECT_NEAR(j["overshoot_percent"].get<double>(), overshoot, 1e-6) << c[1];
    EXPECT_NEAR(j["rise_time_s"].get<double>(), crossing(0.9) - crossing(0.1), 1e-9) << c[1];
    ASSERT_TRUE(j["settling_time_s"].is_number()) << c[1];
    EXPECT_NEAR(j["settling_time_s"].get<double>(), T * static_cast<double>(last_out + 1), 1e-9);
    EXPECT_NEAR(j["ts_s"].get<double>(), T, 0);
    EXPECT_GT(j["peak_abs_voltage_V"].get<double>(), 0);
  }
}

TEST(Servo, TheClosedLoopPolesAreTheCharacteristicPolynomialsRoots) {
  // P = N / D, C = Nc / Dc: the closed loop's poles are the roots of
  // D Dc + N Nc. For C = 2: (z - 1)(z - E) + 2 (n1 z + n2).
  const Motor m;
  const double T = 0.02, a = m.a(), g = m.g(), E = std::exp(-a * T);
  const double n1 = g / (a * a) * (a * T - 1 + E), n2 = g / (a * a) * (1 - E - a * T * E);
  const double c1 = -(1 + E) + 2 * n1, c0 = E + 2 * n2;
  const std::complex<double> disc = std::sqrt(std::complex<double>(c1 * c1 - 4 * c0));
  const std::complex<double> r1 = (-c1 + disc) / 2.0, r2 = (-c1 - disc) / 2.0;
  const auto j = servo_json({"--controller", "p:2", "--linear"});
  ASSERT_EQ(j["closed_loop_poles"].size(), 2u);
  for (const auto& p : j["closed_loop_poles"]) {
    const std::complex<double> z(p[0].get<double>(), p[1].get<double>());
    EXPECT_LT(std::min(std::abs(z - r1), std::abs(z - r2)), 1e-9) << z;
  }
  EXPECT_TRUE(j["margins"].is_object());
}

// A parameter layer with the motor's Coulomb and viscous friction.
std::string friction_layer(const std::string& dir, double tau_f, double viscous) {
  const std::string path = dir + fmt::format("/friction-{}.toml", tau_f);
  testing::write_text(path,
                      fmt::format("format = \"boram-params/1\"\n[motor]\nfriction_torque_Nm = "
                                  "{:.17g}\n[simulation]\nviscous_friction_Nm_s_per_rad = "
                                  "{:.17g}\n",
                                  tau_f, viscous));
  return path;
}

// A design holds with the friction anywhere from none to twice the
// identified (issue 30, item 10): the designed C(z), run again by the command
// itself on the nonlinear loop with the friction at 0, 1 and 2 times the
// design's, meets the spec each time. A motor with little friction (0.1 mN m
// against the paper's 1.9), where a lead-lag can.
TEST(Servo, TheDesignMeetsItsSpecFromNoFrictionToTwiceTheIdentified) {
  testing::TempDir dir;
  const double tau_f = 1e-4;
  auto j =
      servo_json({friction_layer(dir.path(), tau_f, 0), "--design", "overshoot=10,settling=1"});
  ASSERT_TRUE(j.contains("controller"));
  ASSERT_EQ(j["design_friction"].size(), 5u);
  const auto& c = j["controller"];
  std::string zpk = fmt::format("zpk:{}:", c["gain"].get<double>());
  for (std::size_t i = 0; i < c["zeros"].size(); ++i) {
    zpk += fmt::format("{}{}", i ? "," : "", c["zeros"][i].get<double>());
  }
  zpk += ":";
  for (std::size_t i = 0; i < c["poles"].size(); ++i) {
    zpk += fmt::format("{}{}", i ? "," : "", c["poles"][i].get<double>());
  }
  for (double factor : {0.0, 1.0, 2.0}) {
    SCOPED_TRACE(factor);
    j = servo_json({friction_layer(dir.path(), factor * tau_f, 0), "--controller", zpk});
    EXPECT_FALSE(j["linear"].get<bool>());
    EXPECT_LE(j["overshoot_percent"].get<double>(), 10);
    ASSERT_TRUE(j["settling_time_s"].is_number());
    EXPECT_LE(j["settling_time_s"].get<double>(), 1);
    EXPECT_LE(j["peak_abs_voltage_V"].get<double>(), j["supply_V"].get<double>());
  }
}

// The case: on the paper's motor `--design overshoot=5,settling=1.2`
// gave a C(z) that met the spec only because Coulomb friction stopped the
// wheel (19 % overshoot and 2.0 s without it). A lead-lag cannot hold that
// spec from no friction to twice the paper's: refused, with what the best
// design reached at the friction where it misses.
TEST(Servo, AnUnreachableSpecIsRefusedWithWhatIsReachable) {
  const auto r = run_boram({"servo", source_path(kRobot), "--design", "overshoot=5,settling=1.2"});
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("not reachable"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("from none to twice the identified"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("times the identified friction: settling"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

TEST(Servo, ABadControllerIsOneErrorLine) {
  for (const char* c : {"p:", "p:x", "zpk:1:0.5", "zpk:1:0.5,0.2:0.1", "pid:1"}) {
    const auto r = run_boram({"servo", source_path(kRobot), "--controller", c});
    EXPECT_EQ(r.exit_code, 1) << c;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << c << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  const auto r = run_boram({"servo", source_path(kRobot)});
  EXPECT_EQ(r.exit_code, 2) << r.err;
}

// The header of the paper's sisotool design: the golden file (made by
// `boram servo robot.toml --controller zpk:... -o` from datasets/boram-paper)
// is what the command gives, --check says so, and says stale for another
// controller; the difference equation in it is the controller's.
TEST(Servo, TheHeaderIsTheGoldenOneAndCheckTellsStale) {
  const std::string golden = source_path("tests/reference/servo_sisotool.h");
  const std::string zpk = "zpk:7.2686:-0.9733,0.9038:0.71,-0.98";
  auto r = run_boram({"servo", source_path(kRobot), "--controller", zpk, "--check", golden});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("up to date"), std::string::npos) << r.err;
  r = run_boram({"servo", source_path(kRobot), "--controller", "p:2", "--check", golden});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("stale servo header"), std::string::npos) << r.err;
  testing::TempDir dir;
  const std::string out = dir.file("servo.h");
  r = run_boram({"servo", source_path(kRobot), "--controller", zpk, "-o", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string text = testing::read_text(out);
  for (const char* line : {"#define BORAM_SERVO_B0 7.2686f", "#define BORAM_SERVO_B1 0.5051677f",
                           "#define BORAM_SERVO_B2 -6.39395875f", "#define BORAM_SERVO_A1 0.27f",
                           "#define BORAM_SERVO_A2 -0.6958f", "#define BORAM_SERVO_ORDER 2"}) {
    EXPECT_NE(text.find(line), std::string::npos) << line << "\n" << text;
  }
  EXPECT_NE(text.find("#define BORAM_SERVO_TS_US 20000L"), std::string::npos);
}

// The controller's text (what a servo log records) reads back as the same
// controller.
TEST(Servo, TheControllersTextReadsBackAsTheSameController) {
  for (const ServoController& c :
       {ServoController{2, {}, {}}, ServoController{7.2686, {-0.9733, 0.9038}, {0.71, -0.98}},
        ServoController{5.672, {0.84}, {0.607}}, ServoController{-1.5, {}, {0.3}}}) {
    const std::string text = controller_text(c);
    const ServoController back = parse_controller(text);
    EXPECT_EQ(back.gain, c.gain) << text;
    EXPECT_EQ(back.zeros, c.zeros) << text;
    EXPECT_EQ(back.poles, c.poles) << text;
  }
  EXPECT_EQ(controller_text(ServoController{2, {}, {}}), "p:2");
  EXPECT_EQ(controller_text(ServoController{1, {}, {0.5}}), "zpk:1::0.5");
  EXPECT_EQ(parse_controller("zpk:1::0.5").poles, std::vector<double>{0.5});
}

// The firmware's units (bp_servo): b_j in duty steps per count is b_j in V/rad
// times (2 pi / 128) rad/count times 255 / 9 duty/V, by hand for the paper's
// P = 2; the step rounds to whole counts; and the firmware's own loop
// (onboard/boram_servo.c) on a run of counts gives the difference equation in
// volts, scaled and rounded, sample by sample.
TEST(Servo, TheFirmwaresCoefficientsAreTheControllerInCountsAndDutySteps) {
  const bp_servo p2 = firmware_servo(ServoController{2, {}, {}}, kPi / 2, 9, 128);
  EXPECT_EQ(p2.order, 0);
  EXPECT_EQ(p2.step_counts, 32);
  EXPECT_NEAR(p2.b[0], 2.78161, 1e-5);  // 2 V/rad x (2 pi / 128) rad/count x 255 / 9 duty/V
  EXPECT_NEAR(firmware_step_rad(p2, 128), kPi / 2, 1e-12);
  // 1 rad at 128 counts is 20.37 counts: 20 are run.
  EXPECT_EQ(firmware_servo(ServoController{2, {}, {}}, 1.0, 9, 128).step_counts, 20);

  const ServoController siso{7.2686, {-0.9733, 0.9038}, {0.71, -0.98}};
  const bp_servo fw = firmware_servo(siso, kPi / 2, 9, 128);
  ASSERT_EQ(fw.order, 2);
  const DifferenceEquation de = difference_equation(siso);
  bs_loop loop;
  bs_loop_reset(&loop);
  std::vector<double> e(3, 0), u(3, 0);
  const double q = 2 * kPi / 128;
  for (int counts : {0, 0, 1, 3, 6, 10, 15, 20, 24, 27, 29, 31, 32, 33, 33, 32, 32}) {
    const int duty = bs_loop_step(&loop, &fw, static_cast<std::int16_t>(counts));
    std::rotate(e.rbegin(), e.rbegin() + 1, e.rend());
    std::rotate(u.rbegin(), u.rbegin() + 1, u.rend());
    e[0] = (32 - counts) * q;
    u[0] = de.b[0] * e[0] + de.b[1] * e[1] + de.b[2] * e[2] - de.a[1] * u[1] - de.a[2] * u[2];
    const double want = std::clamp(u[0] * 255 / 9, -255.0, 255.0);
    // The firmware computes in binary32: within a rounding of the half step.
    EXPECT_LE(std::abs(duty - want), 0.5 + 1e-4) << counts << ": " << duty << " vs " << want;
  }
  EXPECT_THROW(firmware_servo(ServoController{1, {}, {0.1, 0.2, 0.3, 0.4}}, 1, 9, 128), Error);
  EXPECT_THROW(firmware_servo(ServoController{1, {}, {}}, 0.01, 9, 128), Error);  // 0 counts
  EXPECT_THROW(firmware_servo(ServoController{1, {}, {}}, 1, 0, 128), Error);
}

// The step's metrics of a first-order response theta = s (1 - e^(-t / tau)),
// sampled finely: no overshoot, the 10-90 % rise tau ln 9, the 2 % settling
// tau ln 50; and of a response that overshoots by a known amount.
TEST(Servo, StepMetricsOfKnownResponses) {
  const double tau = 0.2, step = 1.5, dt = 1e-5;
  std::vector<double> t, first, over;
  for (double x = 0; x <= 3; x += dt) {
    t.push_back(x);
    first.push_back(step * (1 - std::exp(-x / tau)));
    // Second order, damping 0.5, natural 10 rad/s: overshoot e^(-pi z / sqrt(1 - z^2)).
    const double z = 0.5, wn = 10, wd = wn * std::sqrt(1 - z * z);
    over.push_back(step *
                   (1 - std::exp(-z * wn * x) *
                            (std::cos(wd * x) + z / std::sqrt(1 - z * z) * std::sin(wd * x))));
  }
  const StepMetrics m = step_metrics(t, first, step);
  EXPECT_EQ(m.overshoot_percent, 0);
  EXPECT_NEAR(m.rise_time_s, tau * std::log(9), 1e-4);
  EXPECT_NEAR(m.settling_time_s, tau * std::log(50), 1e-4);
  EXPECT_NEAR(m.final_error_rad, step * std::exp(-3 / tau), 1e-9);
  const StepMetrics o = step_metrics(t, over, step);
  EXPECT_NEAR(o.overshoot_percent, 100 * std::exp(-kPi * 0.5 / std::sqrt(0.75)), 1e-3);  // 16.3 %
  EXPECT_TRUE(std::isnan(step_metrics(t, std::vector<double>(t.size(), 0.5), step).rise_time_s));
}

// The fit is MATLAB's compare: 100 (1 - |y - y_sim| / |y - mean(y)|).
TEST(Servo, FitPercentIsTheNormalisedFit) {
  const std::vector<double> y = {0, 1, 2, 3};  // mean 1.5, |y - mean| = sqrt(5)
  EXPECT_DOUBLE_EQ(fit_percent(y, y), 100);
  EXPECT_DOUBLE_EQ(fit_percent(y, {1.5, 1.5, 1.5, 1.5}), 0);
  EXPECT_NEAR(fit_percent(y, {0, 1, 2, 4}), 100 * (1 - 1 / std::sqrt(5.0)), 1e-12);
  EXPECT_THROW(fit_percent(y, {0, 1}), Error);
  EXPECT_THROW(fit_percent({1, 1, 1}, {1, 1, 1}), Error);
}

nlohmann::json compare_json(const std::string& params, const std::string& log,
                            const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"servo", source_path(params), "--compare", source_path(log),
                                   "--json"};
  args.insert(args.end(), extra.begin(), extra.end());
  const auto r = run_boram(args);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out.empty() ? "{}" : r.out);
}

const std::string kHardware = "datasets/boram-paper/sim-hardware.toml";

// The bundled servo logs were made by the firmware's loop on the simulated
// hardware (boram synth): simulated on the hardware's own files, the model's
// loop is the log, to the count, and nothing is warned.
TEST(Servo, CompareOnTheTrueHardwareReproducesTheBundledLogs) {
  for (const char* log :
       {"datasets/boram-paper/servo-sisotool.csv", "datasets/boram-paper/servo-p2.csv"}) {
    const auto j = compare_json(kHardware, log);
    ASSERT_EQ(j["wheels"].size(), 2u) << log;
    for (const auto& w : j["wheels"]) {
      EXPECT_GE(w["fit_percent"].get<double>(), 99.5) << log << " " << w;
      EXPECT_EQ(w["measured"]["final_error_rad"], w["simulated"]["final_error_rad"]) << log;
    }
    EXPECT_TRUE(j["warnings"].empty()) << j["warnings"];
    EXPECT_EQ(j["controller"]["gain"].get<double>() > 0, true);
  }
}

// The paper's values with v = duty x supply (no driver drop) do not predict
// the proportional loop on hardware whose L293D drops 1 V: the wheel sticks
// 0.7 rad short of the target (2 V/rad x 0.7 rad is no more than the drop
// and friction take), the model gets within two counts. The command says so
// on stderr and names the drive as the likely cause.
TEST(Servo, ComparePaperModelOnTheHardwareNamesTheDrive) {
  const auto r = run_boram({"servo", source_path(kRobot), "--compare",
                            source_path("datasets/boram-paper/servo-p2.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("does not predict the left wheel"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("voltage drop"), std::string::npos) << r.err;
  const auto j = compare_json(kRobot, "datasets/boram-paper/servo-p2.csv");
  for (const auto& w : j["wheels"]) {
    EXPECT_LT(w["fit_percent"].get<double>(), 0) << w;
    EXPECT_GT(w["measured"]["final_error_rad"].get<double>(), 0.6) << w;
    EXPECT_LT(std::abs(w["simulated"]["final_error_rad"].get<double>()), 0.11) << w;
  }
}

// A log that is not a servo run, or lacks what the comparison needs, is one
// error line naming the log and key.
TEST(Servo, CompareRefusesALogThatIsNotAServoRun) {
  const auto r = run_boram({"servo", source_path(kRobot), "--compare",
                            source_path("datasets/boram-paper/validation.csv")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("not servo"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  const auto both =
      run_boram({"servo", source_path(kRobot), "--compare",
                 source_path("datasets/boram-paper/servo-p2.csv"), "--controller", "p:2"});
  EXPECT_EQ(both.exit_code, 2) << both.err;
}

// A lost frame is a gap, not a shift: the bundled proportional run with
// samples 50 to 59 cut out is still the true model's to the count, and the
// comparison says what is missing. A run without a wheel's duty column, or
// with samples out of order, is one error line naming the log; --ts and
// --step-rad belong to the log with --compare.
TEST(Servo, CompareMatchesTheSamplesAndRefusesALogItCannotUse) {
  testing::TempDir dir;
  const std::string text = testing::read_text(source_path("datasets/boram-paper/servo-p2.csv"));
  std::vector<std::string> lines;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  const auto header = static_cast<std::size_t>(
      std::find_if(lines.begin(), lines.end(),
                   [](const std::string& l) { return l.rfind("t_s,", 0) == 0; }) -
      lines.begin());
  ASSERT_LT(header, lines.size());
  auto join = [](const std::vector<std::string>& v) {
    std::string out;
    for (const std::string& l : v) out += l + "\n";
    return out;
  };
  std::vector<std::string> gap = lines;
  gap.erase(gap.begin() + static_cast<std::ptrdiff_t>(header + 1 + 50),
            gap.begin() + static_cast<std::ptrdiff_t>(header + 1 + 60));
  const std::string gap_log = dir.file("gap.csv");
  testing::write_text(gap_log, join(gap));
  auto r = run_boram({"servo", source_path(kHardware), "--compare", gap_log, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const auto& w : j["wheels"]) EXPECT_GE(w["fit_percent"].get<double>(), 99.5) << w;
  ASSERT_EQ(j["warnings"].size(), 1u) << j["warnings"];
  EXPECT_NE(j["warnings"][0].get<std::string>().find("10 of the run's 200 samples are missing"),
            std::string::npos)
      << j["warnings"];

  std::vector<std::string> swapped = lines;
  std::swap(swapped[header + 5], swapped[header + 6]);
  std::vector<std::string> no_duty = lines;
  no_duty[header] = "t_s,seq,enc_left,enc_right,duty_left,duty_r,accel_x,accel_y,gyro";
  for (const auto& [name, bad, says] :
       {std::tuple<std::string, std::vector<std::string>, std::string>{"swapped.csv", swapped, ""},
        {"no_duty.csv", no_duty, "duty_right"}}) {
    const std::string path = dir.file(name);
    testing::write_text(path, join(bad));
    r = run_boram({"servo", source_path(kHardware), "--compare", path});
    EXPECT_EQ(r.exit_code, 1) << name << ": " << r.err;
    EXPECT_EQ(r.err.rfind("error: " + path, 0), 0u) << r.err;
    EXPECT_NE(r.err.find(says), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  r = run_boram({"servo", source_path(kHardware), "--compare",
                 source_path("datasets/boram-paper/servo-p2.csv"), "--ts", "0.01"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
}

// A servo step the firmware cannot run (less than one count at 128 counts
// per revolution) is refused before the port is opened, naming the
// experiment file's key, and no log is written.
TEST(Servo, CaptureRefusesAStepBelowOneCountBeforeThePort) {
  testing::TempDir dir;
  const std::string exp = dir.file("tiny.toml");
  testing::write_text(
      exp,
      "format = \"boram-experiment/1\"\nexperiment = \"servo\"\n"
      "sample_rate_hz = 50\nduration_s = 3\ncontroller = \"p:2\"\nstep_rad = 0.01\n");
  const std::string log = dir.file("t.csv");
  const auto r = run_boram({"capture", "--port", dir.file("no-such-port"), "--experiment", exp,
                            "-o", log, "--params", source_path(kRobot)});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(r.err.rfind("error: " + exp + ": key 'step_rad' = 0.01: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("0 encoder counts at 128"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(log));
}

}  // namespace servo_test
}  // namespace boram
