// `boram compare-pwm` recommending by the validated fit, and the report's
// motor-and-drive and validation sections, on the bundled logs of the
// simulated hardware (datasets/boram-paper/).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_runner.hpp"
#include "svg_check.hpp"

namespace boram {
namespace compare_pwm_validation_cli_test {

using testing::check_svg;
using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;

const std::string kDir = "datasets/boram-paper/";

TEST(ComparePwmValidationCli, RecommendsTheFrequencyWhoseModelPredictsItsHeldOutStepsBest) {
  const auto start = std::chrono::steady_clock::now();
  auto r = run_boram({"compare-pwm", source_path(kDir + "torque-speed-3921.csv"),
                      source_path(kDir + "torque-speed-31370.csv"), "--params",
                      source_path(kDir + "sim-hardware.toml"), "--json"});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  // The keys kept from the spread rule, and the new ones.
  for (const char* key : {"recommended_pwm_hz", "reference_duty", "K_Nm_per_A", "R_ohm",
                          "inertia_kgm2", "friction_torque_Nm", "frequencies", "recommended_by",
                          "smallest_spread_pwm_hz", "viscous_friction_Nm_s_per_rad"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  ASSERT_EQ(j["frequencies"].size(), 2u);
  double best_fit = -1e300, best_hz = 0, smallest_spread = 1e300, smallest_hz = 0;
  for (const auto& f : j["frequencies"]) {
    ASSERT_TRUE(f["validated_fit_percent"].is_number()) << f.dump();
    ASSERT_TRUE(f["slope_spread"].is_number());
    const auto& v = f["validation"];
    EXPECT_EQ(v["method"], "2-fold over steps");
    ASSERT_EQ(v["folds"].size(), 2u);
    // The two folds hold out complementary halves of the run.
    EXPECT_EQ(v["folds"][0]["fitted_on"], v["folds"][1]["held_out"]);
    EXPECT_EQ(v["folds"][1]["fitted_on"], v["folds"][0]["held_out"]);
    EXPECT_NEAR(v["split_time_s"][0].get<double>(), 14.0, 0.01);  // the 4 s rest before 0.778
    // The pooled fit is the folds' residuals over their deviations:
    // fit = 100 (1 - rmse sqrt(n) / sqrt(sum dev^2)); check it from the folds'.
    double n = 0, res = 0;
    for (const auto& fold : v["folds"]) {
      n += fold["samples"].get<double>();
      res += std::pow(fold["rmse_rad_s"].get<double>(), 2) * fold["samples"].get<double>();
    }
    EXPECT_NEAR(std::sqrt(res / n), v["rmse_rad_s"].get<double>(), 1e-9);
    EXPECT_EQ(f["validated_fit_percent"], v["fit_percent"]);
    const double fit = f["validated_fit_percent"].get<double>();
    std::printf("%g Hz: validated fit %.2f %% (folds %.2f, %.2f), slope spread %.4f\n",
                f["pwm_hz"].get<double>(), fit, v["folds"][0]["fit_percent"].get<double>(),
                v["folds"][1]["fit_percent"].get<double>(), f["slope_spread"].get<double>());
    // Near the 128-count encoder's quantisation floor (73-81 % for the
    // plant's own model on this schedule, tests/cross_validation_test.cpp).
    EXPECT_GT(fit, 60);
    EXPECT_LE(fit, 100);
    if (fit > best_fit) best_fit = fit, best_hz = f["pwm_hz"].get<double>();
    if (f["slope_spread"].get<double>() < smallest_spread) {
      smallest_spread = f["slope_spread"].get<double>();
      smallest_hz = f["pwm_hz"].get<double>();
    }
  }
  // The rule: the best validated fit, unless the other is within the tie
  // (kValidatedFitTie_percent, 2 points): then the smallest slope spread.
  double other_fit = 0;
  for (const auto& f : j["frequencies"]) {
    if (f["pwm_hz"].get<double>() != best_hz) other_fit = f["validated_fit_percent"].get<double>();
  }
  const bool tie = best_fit - other_fit <= 2.0;
  EXPECT_EQ(j["recommended_by"], tie ? "validated_fit_tie_slope_spread" : "validated_fit");
  EXPECT_EQ(j["recommended_pwm_hz"].get<double>(), tie ? smallest_hz : best_hz);
  EXPECT_EQ(j["smallest_spread_pwm_hz"].get<double>(), smallest_hz);
  std::printf("compare-pwm on the two bundled logs: %.1f s\n", seconds);

  // The text names the validated fit beside the spread.
  auto t = run_boram({"compare-pwm", source_path(kDir + "torque-speed-3921.csv"),
                      source_path(kDir + "torque-speed-31370.csv"), "--params",
                      source_path(kDir + "sim-hardware.toml")});
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("validated fit"), std::string::npos);
  EXPECT_NE(t.out.find(tie ? "validated fits within" : "best validated fit"), std::string::npos)
      << t.out;
}

// The first `seconds` of a log (its metadata kept).
void truncated_log(const std::string& from, const std::string& to, double seconds) {
  std::ifstream in(from);
  std::ofstream out(to);
  std::string line;
  bool header = false;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') {
      out << line << "\n";
      continue;
    }
    if (!header) {
      out << line << "\n";
      header = true;
      continue;
    }
    if (std::stod(line.substr(0, line.find(','))) >= seconds) break;
    out << line << "\n";
  }
}

TEST(ComparePwmValidationCli, FallsBackToTheSpreadWhenAFrequencyCannotBeCrossValidated) {
  TempDir dir;
  // 3921 Hz: its first step and rest only (one curve, nothing to split).
  truncated_log(source_path(kDir + "torque-speed-3921.csv"), dir.file("one-step.csv"), 7.0);
  auto r = run_boram({"compare-pwm", dir.file("one-step.csv"),
                      source_path(kDir + "torque-speed-31370.csv"), "--params",
                      source_path(kDir + "sim-hardware.toml"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["recommended_by"], "slope_spread");
  EXPECT_EQ(j["recommended_pwm_hz"], 31370);
  EXPECT_EQ(j["smallest_spread_pwm_hz"], 31370);
  EXPECT_TRUE(j["frequencies"][0]["validated_fit_percent"].is_null());
  EXPECT_NE(j["frequencies"][0]["validation"]["refused"].get<std::string>().find("cannot split"),
            std::string::npos);
  EXPECT_TRUE(j["frequencies"][1]["validated_fit_percent"].is_number());
  EXPECT_NE(r.err.find("recommending by the slope spread"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("3921 Hz"), std::string::npos) << r.err;
}

TEST(ComparePwmValidationCli, AValidationLogIsHeldOutForItsFrequency) {
  auto r =
      run_boram({"compare-pwm", source_path(kDir + "torque-speed-31370.csv"),
                 source_path(kDir + "torque-speed-3921.csv"), source_path(kDir + "validation.csv"),
                 "--params", source_path(kDir + "sim-hardware.toml"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  const auto& f31 = j["frequencies"][1];
  ASSERT_EQ(f31["pwm_hz"], 31370);
  EXPECT_EQ(f31["validation"]["method"], "held-out logs");
  ASSERT_EQ(f31["validation"]["folds"].size(), 1u);
  EXPECT_NE(f31["validation"]["folds"][0]["held_out"].get<std::string>().find("validation.csv"),
            std::string::npos);
  EXPECT_EQ(j["frequencies"][0]["validation"]["method"], "2-fold over steps");
  EXPECT_NE(r.err.find("validated differently"), std::string::npos) << r.err;
}

TEST(ReportCli, ShowsTheMotorAndDriveAndTheValidation) {
  TempDir dir;
  const std::string hw = source_path(kDir + "sim-hardware.toml");
  const std::string ts = source_path(kDir + "torque-speed-3921.csv");
  const std::string val = source_path(kDir + "validation.csv");
  // The identified model, as a user would make it, then the report.
  auto fit = run_boram({"fit", "motor", ts, "--params", hw, "--json", "--write-params",
                        dir.file("identified.toml")});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  nlohmann::json fj = nlohmann::json::parse(fit.out);
  auto v = run_boram({"validate", val, "--params", hw, dir.file("identified.toml"), "--json"});
  ASSERT_EQ(v.exit_code, 0) << v.err;
  nlohmann::json vj = nlohmann::json::parse(v.out);
  auto r = run_boram(
      {"report", hw, dir.file("identified.toml"), ts, val, "-o", dir.file("out"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  const std::string sections = j["sections"].dump();
  EXPECT_NE(sections.find("\"motor-model\""), std::string::npos) << sections;
  EXPECT_NE(sections.find("\"validation\""), std::string::npos) << sections;
  const std::string html = read_text(dir.file("out/report.html"));
  auto page = check_svg(html);
  ASSERT_TRUE(page.well_formed) << page.error;
  EXPECT_EQ(page.duplicate_id(), "");
  // torque-speed, validation, gains, simulate; the validation overlay and the
  // balance trace again at the top (the "At a glance" section).
  EXPECT_EQ(page.svg_elements, 6);
  // The motor section is `boram fit motor`'s on the same log: structure, K
  // and R (encoder runs alone: the interval from the structure, not a
  // sigma), the explanation verbatim, the BIC table.
  EXPECT_NE(html.find("Motor and drive"), std::string::npos);
  EXPECT_NE(html.find("chosen (smallest BIC)"), std::string::npos);
  ASSERT_TRUE(fj["identifiability"]["K_and_R_undetermined"].get<bool>());
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.6g to %.6g", fj["K_Nm_per_A_interval"][0].get<double>(),
                fj["K_Nm_per_A_interval"][1].get<double>());
  EXPECT_NE(html.find(buf), std::string::npos) << buf;
  std::snprintf(buf, sizeof buf, "%.6g to %.6g", fj["R_ohm_interval"][0].get<double>(),
                fj["R_ohm_interval"][1].get<double>());
  EXPECT_NE(html.find(buf), std::string::npos) << buf;
  EXPECT_NE(html.find("not determined by these runs"), std::string::npos);
  std::string explanation = fj["identifiability"]["explanation"].get<std::string>();
  // As the page escapes it.
  for (std::size_t p = 0; (p = explanation.find('>', p)) != std::string::npos; p += 4) {
    explanation.replace(p, 1, "&gt;");
  }
  EXPECT_NE(html.find(explanation), std::string::npos);
  for (const auto& c : fj["candidates"]) {
    EXPECT_NE(html.find("<td>" + c["structure"].get<std::string>() + "</td>"), std::string::npos);
  }
  // The validation section is `boram validate`'s.
  EXPECT_NE(html.find("Validation (boram validate)"), std::string::npos);
  std::snprintf(buf, sizeof buf, ">%.2f<", vj["fit_percent"].get<double>());
  EXPECT_NE(html.find(buf), std::string::npos) << buf;
  EXPECT_NE(html.find("h-bridge"), std::string::npos);
}

}  // namespace compare_pwm_validation_cli_test
}  // namespace boram
