// The workflow layer (src/workflow/, docs/architecture.md): one rule for the
// wheel every command reads, and one PWM comparison that `boram compare-pwm`
// and `boram report` share. Checked on logs where a second rule would give
// another answer, so that a command going its own way shows.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <regex>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "core/torque_speed_synth.hpp"
#include "fixtures/synth_logs.hpp"
#include "formats/log.hpp"
#include "workflow/compare_pwm.hpp"
#include "workflow/drop_weight.hpp"
#include "workflow/torque_speed.hpp"
#include "workflow/wheel.hpp"

namespace boram {
namespace workflow_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";

IdealMotor paper_motor() {
  IdealMotor m;
  m.torque_constant_Nm_per_A = 0.4199;
  m.resistance_ohm = 119.1;
  m.inertia_kgm2 = 0.00053;
  m.friction_torque_Nm = 0.0019;
  return m;
}

std::int64_t span(const std::vector<std::int64_t>& c) {
  auto [lo, hi] = std::minmax_element(c.begin(), c.end());
  return *hi - *lo;
}

// Both wheels' columns of two one-wheel logs, cut to the shorter one.
Log two_wheels(Log left, const Log& right) {
  std::size_t n = std::min(left.t_s.size(), right.t_s.size());
  left.t_s.resize(n);
  left.seq.resize(n);
  left.enc_left.resize(n);
  if (!left.duty_left.empty()) left.duty_left.resize(n);
  left.enc_right.assign(right.enc_right.begin(), right.enc_right.begin() + static_cast<long>(n));
  if (!right.duty_right.empty()) {
    left.duty_right.assign(right.duty_right.begin(),
                           right.duty_right.begin() + static_cast<long>(n));
  }
  return left;
}

// A wheel rocked back and forth by `amplitude` counts every `period_s`,
// ending where it started: a long path, a small span.
std::vector<std::int64_t> rocking(const std::vector<double>& t_s, double amplitude,
                                  double period_s) {
  std::vector<std::int64_t> c;
  for (double t : t_s) {
    double phase = std::fmod(t / period_s, 1.0);
    double tri = phase < 0.5 ? 4 * phase - 1 : 3 - 4 * phase;  // -1 .. 1 .. -1
    c.push_back(std::llround(amplitude * (tri + 1) / 2));
  }
  return c;
}

TEST(WheelRule, TotalPathIsTheSumOfCountChanges) {
  EXPECT_EQ(workflow::travel_counts({}), 0);
  EXPECT_EQ(workflow::travel_counts({7}), 0);
  // 0 -> 5 -> 2 -> 2 -> -4 -> 1: 5 + 3 + 0 + 6 + 5.
  EXPECT_EQ(workflow::travel_counts({0, 5, 2, 2, -4, 1}), 19);
}

TEST(WheelRule, TheWheelThatTravelledFurthestNotTheOneWithTheWiderSpan) {
  Log log;
  log.path = "two.csv";
  for (int i = 0; i < 1000; ++i) log.t_s.push_back(0.01 * i);
  log.enc_left = rocking(log.t_s, 80, 0.5);  // span 80, about 20 x 160 counts of path
  for (int i = 0; i < 1000; ++i) log.enc_right.push_back(i * 120 / 999);  // steady 0 -> 120
  ASSERT_LT(span(log.enc_left), span(log.enc_right));  // max minus min would pick right
  ASSERT_GT(workflow::travel_counts(log.enc_left), 10 * workflow::travel_counts(log.enc_right));
  EXPECT_EQ(workflow::choose_wheel(log, std::nullopt), "left");
  EXPECT_EQ(workflow::choose_wheel(log, std::string("right")), "right");
  // A single encoder column is that wheel; none, or a missing forced one, is an error.
  Log right_only = log;
  right_only.enc_left.clear();
  EXPECT_EQ(workflow::choose_wheel(right_only, std::nullopt), "right");
  EXPECT_THROW(workflow::choose_wheel(right_only, std::string("left")), Error);
  right_only.enc_right.clear();
  EXPECT_THROW(workflow::choose_wheel(right_only, std::nullopt), Error);
  EXPECT_THROW(workflow::choose_wheel(log, std::string("middle")), Error);
}

// A torque-speed log whose left wheel runs steps of alternating sign (a long
// path back and forth, net about zero) and whose right wheel runs one slow
// step a little further than the left wheel's span: `fit torque-speed` and
// `fit joint` both read the left wheel, and recover its motor.
TEST(WheelRuleCli, TorqueSpeedAndJointReadTheWheelThatTravelledFurthest) {
  TempDir dir;
  IdealMotor m = paper_motor();
  std::vector<SynthStep> alternating;
  for (double d : {0.556, -0.556, 0.778, -0.778}) alternating.push_back({d, 3.0, 4.0, m});
  SynthTrace left = synthesize_torque_speed(alternating, 9.0, 0.002, 256, 1.0);
  std::vector<std::pair<std::string, std::string>> meta = {{"supply_V", "9"}, {"pwm_hz", "31370"}};
  Log l = synthetic_log(left, "torque-speed", 256, 0.002, meta, "left");
  // The right wheel: one step whose net travel is 1.2 times the left's span.
  const double target = 1.2 * static_cast<double>(span(l.enc_left));
  SynthTrace probe = synthesize_torque_speed({{0.556, 1.0, 27.0, m}}, 9.0, 0.002, 256, 1.0);
  const double per_second = static_cast<double>(span(probe.counts));
  SynthTrace right = synthesize_torque_speed(
      {{0.556, target / per_second, 28.0 - target / per_second, m}}, 9.0, 0.002, 256, 1.0);
  Log log = two_wheels(l, synthetic_log(right, "torque-speed", 256, 0.002, meta, "right"));
  ASSERT_GT(span(log.enc_right), span(log.enc_left));
  ASSERT_GT(workflow::travel_counts(log.enc_left), workflow::travel_counts(log.enc_right));
  write_log(dir.file("ts.csv"), log);

  auto ts = run_boram(
      {"fit", "torque-speed", dir.file("ts.csv"), "--params", source_path(kPaperRobot), "--json"});
  ASSERT_EQ(ts.exit_code, 0) << ts.err;
  nlohmann::json t = nlohmann::json::parse(ts.out);
  ASSERT_EQ(t["curves"].size(), 4u);  // the right wheel has one step
  for (const auto& c : t["curves"]) {
    EXPECT_EQ(c["log"], dir.file("ts.csv") + " (left wheel)");
    EXPECT_NEAR(c["K_Nm_per_A"].get<double>(), 0.4199, 0.01 * 0.4199);
    EXPECT_NEAR(c["R_ohm"].get<double>(), 119.1, 0.01 * 119.1);
  }

  IdealMotor w = m;
  w.load_mass_kg = 0.059;
  w.pulley_radius_m = 0.0293;
  write_log(dir.file("drop.csv"),
            synthetic_log(synthesize_drop_weight(w, 0.5, 1.0, 6.0, 0.002, 256), "drop-weight", 256,
                          0.002, {{"load_mass_kg", "0.059"}, {"pulley_radius_m", "0.0293"}}));
  auto joint = run_boram({"fit", "joint", dir.file("drop.csv"), dir.file("ts.csv"), "--json"});
  ASSERT_EQ(joint.exit_code, 0) << joint.err;
  nlohmann::json j = nlohmann::json::parse(joint.out);
  ASSERT_EQ(j["curves"].size(), 4u);
  for (const auto& c : j["curves"]) EXPECT_EQ(c["log"], dir.file("ts.csv") + " (left wheel)");
  EXPECT_NEAR(j["R_ohm"].get<double>(), 119.1, 0.01 * 119.1);
}

// A drop-weight log whose left wheel carries the weight and whose right
// wheel was rocked back and forth (a longer path, a narrower span): `fit
// drop-weight` and `fit joint` both read the right wheel and refuse it, as
// they do when told --wheel right; told --wheel left, both fit the weight's
// wheel and agree on J.
TEST(WheelRuleCli, DropWeightAndJointReadTheSameWheel) {
  TempDir dir;
  IdealMotor w = paper_motor();
  w.load_mass_kg = 0.059;
  w.pulley_radius_m = 0.0293;
  Log log = synthetic_log(synthesize_drop_weight(w, 0.5, 1.0, 6.0, 0.002, 256), "drop-weight", 256,
                          0.002, {{"load_mass_kg", "0.059"}, {"pulley_radius_m", "0.0293"}});
  log.enc_right = rocking(log.t_s, 0.5 * static_cast<double>(span(log.enc_left)), 0.5);
  ASSERT_LT(span(log.enc_right), span(log.enc_left));
  ASSERT_GT(workflow::travel_counts(log.enc_right), workflow::travel_counts(log.enc_left));
  write_log(dir.file("drop.csv"), log);
  // The torque-speed log: the same motor on both wheels, so that --wheel
  // right reads an equal log.
  SynthTrace steps = synthesize_torque_speed(
      {{0.556, 3.0, 4.0, paper_motor()}, {0.778, 3.0, 4.0, paper_motor()}}, 9.0, 0.002, 256, 1.0);
  const std::vector<std::pair<std::string, std::string>> meta = {{"supply_V", "9"},
                                                                 {"pwm_hz", "31370"}};
  write_log(dir.file("ts.csv"),
            two_wheels(synthetic_log(steps, "torque-speed", 256, 0.002, meta, "left"),
                       synthetic_log(steps, "torque-speed", 256, 0.002, meta, "right")));

  auto dw = run_boram({"fit", "drop-weight", dir.file("drop.csv"), "--json"});
  EXPECT_EQ(dw.exit_code, 1);
  EXPECT_NE(dw.err.find(dir.file("drop.csv") + ": right wheel: "), std::string::npos) << dw.err;
  // The joint fit's refusal names no wheel: it is the one it gives when told
  // --wheel right.
  auto joint = run_boram({"fit", "joint", dir.file("drop.csv"), dir.file("ts.csv"), "--json"});
  EXPECT_EQ(joint.exit_code, 1);
  auto joint_right = run_boram(
      {"fit", "joint", dir.file("drop.csv"), dir.file("ts.csv"), "--json", "--wheel", "right"});
  EXPECT_EQ(joint.err, joint_right.err);
  EXPECT_EQ(
      dw.err,
      run_boram({"fit", "drop-weight", dir.file("drop.csv"), "--json", "--wheel", "right"}).err);

  dw = run_boram({"fit", "drop-weight", dir.file("drop.csv"), "--json", "--wheel", "left"});
  ASSERT_EQ(dw.exit_code, 0) << dw.err;
  nlohmann::json d = nlohmann::json::parse(dw.out);
  EXPECT_EQ(d["wheel"], "left");
  EXPECT_NEAR(d["J_kgm2"].get<double>(), 0.00053, 0.01 * 0.00053);
  joint = run_boram(
      {"fit", "joint", dir.file("drop.csv"), dir.file("ts.csv"), "--json", "--wheel", "left"});
  ASSERT_EQ(joint.exit_code, 0) << joint.err;
  nlohmann::json j = nlohmann::json::parse(joint.out);
  EXPECT_EQ(j["drop_weight"][0]["log"], dir.file("drop.csv") + " (left wheel)");
  EXPECT_NEAR(j["J_kgm2"].get<double>(), d["J_kgm2"].get<double>(), 0.01 * 0.00053);
}

TEST(DropWeightRequest, DefaultsAreTheFitsAndFlagsOverrideTheMetadata) {
  const workflow::DropWeightRequest r;
  EXPECT_EQ(r.edge_jitter_counts, DropWeightOptions{}.edge_jitter_counts);
  EXPECT_EQ(r.gravity_m_s2, DropWeightSetup{}.gravity_m_s2);
  const DropWeightOptions o = workflow::drop_weight_options(r);
  EXPECT_TRUE(o.cell_likelihood);
  workflow::DropWeightRequest zero;
  zero.edge_jitter_counts = 0;
  EXPECT_FALSE(workflow::drop_weight_options(zero).cell_likelihood);
  zero.edge_jitter_counts = 0.5;
  EXPECT_THROW(workflow::drop_weight_options(zero), Error);

  Log log;
  log.path = "d.csv";
  log.set_meta("load_mass_kg", "0.059");
  log.set_meta("pulley_radius_m", "0.0293");
  workflow::DropWeightRequest flags;
  flags.mass_kg = 0.1;
  const DropWeightSetup s = workflow::drop_weight_setup(log, flags);
  EXPECT_EQ(s.load_mass_kg, 0.1);
  EXPECT_EQ(s.pulley_radius_m, 0.0293);
  Log bare;
  bare.path = "bare.csv";
  try {
    workflow::drop_weight_setup(bare, r);
    ADD_FAILURE() << "no load_mass_kg accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bare.csv: missing metadata key 'load_mass_kg'"),
              std::string::npos)
        << e.what();
  }
}

// The workflow names a flag only when the command says it has one (the
// report has no --mass-kg or --inertia-kgm2).
TEST(WorkflowMessages, NameTheCommandsFlagsOnly) {
  Log bare;
  bare.path = "bare.csv";
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    ADD_FAILURE() << "no error";
    return std::string();
  };
  workflow::DropWeightRequest none;
  const std::string plain = message([&] { workflow::drop_weight_setup(bare, none); });
  EXPECT_EQ(plain, "bare.csv: missing metadata key 'load_mass_kg' (a '# load_mass_kg = ...' line)");
  workflow::DropWeightRequest flagged;
  flagged.flags.mass_kg = "--mass-kg";
  EXPECT_NE(
      message([&] { workflow::drop_weight_setup(bare, flagged); }).find("and no --mass-kg given"),
      std::string::npos);
  none.gravity_m_s2 = -1;
  flagged.gravity_m_s2 = -1;
  flagged.flags.gravity_m_s2 = "--gravity-m-s2";
  bare.set_meta("load_mass_kg", "0.059");
  bare.set_meta("pulley_radius_m", "0.0293");
  EXPECT_EQ(message([&] { workflow::drop_weight_setup(bare, none); }),
            "gravity_m_s2 = -1: must be positive");
  EXPECT_EQ(message([&] { workflow::drop_weight_setup(bare, flagged); }),
            "--gravity-m-s2 -1: must be positive");

  const std::string j = message([] { workflow::resolve_mechanics({}, nullptr, true); });
  EXPECT_EQ(j.find("--"), std::string::npos) << j;
  EXPECT_NE(j.find("missing J: give a parameter file with motor.inertia_kgm2"), std::string::npos)
      << j;
  workflow::MechanicsRequest r;
  r.inertia_flag = "--inertia-kgm2";
  EXPECT_NE(message([&] {
              workflow::resolve_mechanics(r, nullptr, true);
            }).find("missing J: give --inertia-kgm2 or a parameter file"),
            std::string::npos);
  r.inertia_kgm2 = -1;
  EXPECT_EQ(message([&] { workflow::resolve_mechanics(r, nullptr, true); }),
            "--inertia-kgm2 -1: must be positive");
}

TorqueSpeedCurve curve(double pwm_hz, double slope, const std::string& source) {
  TorqueSpeedCurve c;
  c.pwm_hz = pwm_hz;
  c.slope_Nm_s_per_rad = slope;
  c.source = source;
  return c;
}

double population_spread(const std::vector<double>& s) {
  double mean = 0, var = 0;
  for (double x : s) mean += x / static_cast<double>(s.size());
  for (double x : s) var += (x - mean) * (x - mean) / static_cast<double>(s.size());
  return std::sqrt(var) / std::abs(mean);
}

TEST(ComparePwmRule, GroupsReferencesSpreadsAndTheSmallestSpreadAmongPairs) {
  // 1000 Hz: one curve (no spread, never recommended, however flat);
  // 3921 Hz: spread 0.2; 10000 Hz: spread about 0.0167; 31370 Hz: 0.1.
  std::vector<TorqueSpeedCurve> curves = {curve(31370, -0.0011, "a"),   curve(3921, -0.0012, "b"),
                                          curve(1000, -0.001, "c"),     curve(10000, -0.00118, "d"),
                                          curve(3921, -0.0018, "e"),    curve(31370, -0.0009, "f"),
                                          curve(10000.4, -0.00122, "g")};
  const workflow::PwmComparison cmp = workflow::compare_pwm(curves);
  ASSERT_EQ(cmp.frequencies.size(), 4u);
  EXPECT_EQ(cmp.frequencies[0].pwm_hz, 1000);
  EXPECT_EQ(cmp.frequencies[1].pwm_hz, 3921);
  EXPECT_EQ(cmp.frequencies[2].pwm_hz, 10000);
  EXPECT_EQ(cmp.frequencies[2].curves.size(), 2u);  // 10000.4 Hz rounds to 10000
  EXPECT_EQ(cmp.frequencies[3].pwm_hz, 31370);
  EXPECT_TRUE(std::isnan(cmp.frequencies[0].slope_spread));
  EXPECT_NEAR(cmp.frequencies[1].slope_spread, population_spread({-0.0012, -0.0018}), 1e-12);
  EXPECT_NEAR(cmp.frequencies[2].slope_spread, population_spread({-0.00118, -0.00122}), 1e-12);
  EXPECT_NEAR(cmp.frequencies[3].slope_spread, population_spread({-0.0011, -0.0009}), 1e-12);
  // The reference: the smallest |slope| of each frequency.
  EXPECT_EQ(cmp.frequencies[1].curves[cmp.frequencies[1].reference].source, "b");
  EXPECT_EQ(cmp.frequencies[3].curves[cmp.frequencies[3].reference].source, "f");
  ASSERT_TRUE(cmp.recommended.has_value());
  EXPECT_EQ(*cmp.recommended, 2u);
  const auto groups = workflow::figure_groups(cmp);
  ASSERT_EQ(groups.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(groups[i].recommended, i == 2) << i;

  EXPECT_TRUE(workflow::several_pwm_frequencies(curves));
  EXPECT_FALSE(workflow::several_pwm_frequencies({curves[0], curves[5]}));
  EXPECT_FALSE(workflow::compare_pwm({curves[2]}).recommended.has_value());
  curves.push_back(curve(0, -0.001, "unknown.csv (left wheel)"));
  EXPECT_FALSE(workflow::several_pwm_frequencies(curves));
  EXPECT_THROW(workflow::compare_pwm(curves), Error);
}

// Three frequencies, the middle one the most linear: `compare-pwm` and the
// report's spread table recommend the same one, with the same spreads.
TEST(ComparePwmRuleCli, ReportAndComparePwmRecommendTheSameFrequency) {
  TempDir dir;
  std::vector<double> duties = {0.333, 0.556, 0.778, 1.0};
  auto varying = [&](double growth) {
    std::vector<SynthStep> steps;
    for (double d : duties) {
      IdealMotor m = paper_motor();
      m.resistance_ohm = 119.1 / (1 + growth * (d - 0.333));  // damping K^2/R grows with duty
      steps.push_back({d, 3.0, 4.0, m});
    }
    return steps;
  };
  const std::vector<std::pair<double, double>> freq_growth = {
      {3921, 0.8}, {10000, 0.03}, {31370, 0.3}};
  std::vector<std::string> logs;
  for (const auto& [hz, growth] : freq_growth) {
    std::string path = dir.file(fmt::format("ts{}.csv", hz));
    write_log(path, synthetic_log(synthesize_torque_speed(varying(growth), 9.0, 0.002, 256, 1.0),
                                  "torque-speed", 256, 0.002,
                                  {{"supply_V", "9"}, {"pwm_hz", fmt::format("{}", hz)}}));
    logs.push_back(path);
  }
  std::vector<std::string> args = {"compare-pwm"};
  args.insert(args.end(), logs.begin(), logs.end());
  args.insert(args.end(), {"--params", source_path(kPaperRobot), "--json"});
  auto cmp = run_boram(args);
  ASSERT_EQ(cmp.exit_code, 0) << cmp.err;
  nlohmann::json j = nlohmann::json::parse(cmp.out);
  EXPECT_EQ(j["recommended_pwm_hz"], 10000);

  std::vector<std::string> rargs = {"report", source_path(kPaperRobot)};
  rargs.insert(rargs.end(), logs.begin(), logs.end());
  rargs.insert(rargs.end(), {"-o", dir.file("out")});
  auto rep = run_boram(rargs);
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  const std::string html = read_text(dir.file("out/report.html"));
  // The spread table's rows: frequency, curves, spread, validated fit,
  // validation method, "recommended" or "".
  std::regex row(
      "<tr><td[^>]*>([0-9.]+)</td><td[^>]*>([0-9]+)</td><td[^>]*>([0-9.e+-]+)</td>"
      "<td[^>]*>([0-9.-]+)</td><td[^>]*>([^<]*)</td><td[^>]*>(recommended)?</td></tr>");
  std::vector<std::pair<double, double>> rows;
  double recommended = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), row); it != std::sregex_iterator();
       ++it) {
    rows.emplace_back(std::stod((*it)[1]), std::stod((*it)[3]));
    if ((*it)[6].matched) recommended = std::stod((*it)[1]);
  }
  ASSERT_EQ(rows.size(), 3u) << html.substr(html.find("Slope spread"), 2000);
  EXPECT_EQ(recommended, j["recommended_pwm_hz"].get<double>());
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(rows[i].first, j["frequencies"][i]["pwm_hz"].get<double>());
    const double spread = j["frequencies"][i]["slope_spread"].get<double>();
    EXPECT_NEAR(rows[i].second, spread, 1e-3 * spread);  // the page shows 4 digits
  }
  // The page's reference curve is the one compare-pwm stands behind: the
  // recommended frequency's, not the smallest |slope| over every frequency.
  const std::string reference =
      fmt::format("{:.1f} %, {} Hz: K ", 100 * j["reference_duty"].get<double>(),
                  j["recommended_pwm_hz"].get<int>());
  const std::size_t at = html.find(reference);
  ASSERT_NE(at, std::string::npos) << reference;
  const std::string label = html.substr(at, html.find('<', at) - at);
  EXPECT_EQ(label.substr(label.size() - 6), "(ref.)") << label;
}

}  // namespace workflow_test
}  // namespace boram
