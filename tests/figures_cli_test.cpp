// Every command's --plot end to end, on synthetic or bundled data: the figure
// parses as SVG and holds the series it should, counted in gnuplot's plot
// groups; PNG by extension; bad extensions and a missing gnuplot fail cleanly.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "svg_check.hpp"

namespace boram {
namespace figures_cli_test {

using testing::check_svg;
using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::text_layout_faults;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";

// No text of the figure overlaps another or runs off the picture
// (tests/svg_check.hpp; tests/figure_layout_test.cpp for the other figures).
void expect_text_laid_out(const testing::SvgSummary& s) {
  std::string all;
  for (const std::string& f : text_layout_faults(s)) all += f + "\n";
  EXPECT_TRUE(all.empty()) << all;
}

class ScopedPath {
 public:
  explicit ScopedPath(const std::string& value) {
    const char* old = std::getenv("PATH");
    old_ = old ? old : "";
    setenv("PATH", value.c_str(), 1);
  }
  ~ScopedPath() { setenv("PATH", old_.c_str(), 1); }

 private:
  std::string old_;
};

TEST(FiguresCli, GainsPlotShowsEveryPoleInTheZPlane) {
  TempDir dir;
  auto r = run_boram({"gains", source_path(kPaperRobot), "--json", "--plot", dir.file("g.svg")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  auto s = check_svg(read_text(dir.file("g.svg")));
  ASSERT_TRUE(s.well_formed) << s.error;
  expect_text_laid_out(s);
  // Both panels draw the unit circle, the open- and the closed-loop poles.
  auto closed = s.named("closed loop: eig(Ad - Bd K)");
  auto open = s.named("open loop: eig(Ad)");
  ASSERT_EQ(closed.size(), 2u);
  ASSERT_EQ(open.size(), 2u);
  EXPECT_EQ(s.named("unit circle |z| = 1").size(), 2u);
  int n_closed = static_cast<int>(j["closed_loop_poles"].size());
  int n_open = static_cast<int>(j["open_loop_poles"].size());
  for (int panel = 0; panel < 2; ++panel) {
    EXPECT_EQ(closed[panel].markers, n_closed) << panel;
    EXPECT_EQ(open[panel].markers, n_open) << panel;
  }
  EXPECT_TRUE(s.has_text("robot.toml"));  // the title names the input
  EXPECT_TRUE(s.has_text("Re z"));
  EXPECT_TRUE(s.has_text("Im z"));
}

TEST(FiguresCli, GainsPlotIsPngByExtension) {
  TempDir dir;
  auto r = run_boram({"gains", source_path(kPaperRobot), "--plot", dir.file("g.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_text(dir.file("g.png")).substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
}

TEST(FiguresCli, UnknownFigureExtensionIsAUsageError) {
  TempDir dir;
  auto r = run_boram({"gains", source_path(kPaperRobot), "--plot", dir.file("g.jpg")});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find(".jpg"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("g.jpg")));
}

TEST(FiguresCli, MissingGnuplotIsOneErrorLineNamingThePackage) {
  TempDir dir, empty;
  testing::RunResult r;
  {
    ScopedPath hide(empty.path());
    r = run_boram({"gains", source_path(kPaperRobot), "--plot", dir.file("g.svg"), "-o",
                   dir.file("gains.h")});
  }
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("gnuplot-nox"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("g.svg")));
  EXPECT_FALSE(std::filesystem::exists(dir.file("gains.h")));  // nothing half done
}

}  // namespace figures_cli_test
}  // namespace boram

namespace boram {
namespace figures_cli_test {

// Synthetic logs from `boram synth` on the paper's robot (exact motor, no
// [simulation] effects), one experiment file each.
std::string synth(const TempDir& dir, const std::string& experiment, const std::string& name) {
  auto r = run_boram({"synth", source_path("experiments/" + experiment), "--plant",
                      source_path(kPaperRobot), "-o", dir.file(name)});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return dir.file(name);
}

bool any_title_starts_with(const testing::SvgSummary& s, const std::string& prefix,
                           std::size_t* count = nullptr) {
  std::size_t n = 0;
  for (const auto& p : s.plots) n += !p.legend && p.title.rfind(prefix, 0) == 0;
  if (count) *count = n;
  return n > 0;
}

TEST(FiguresCli, DropWeightPlotShowsAngleRateResidualsAndEvents) {
  TempDir dir;
  std::string log = synth(dir, "drop-weight.toml", "drop.csv");
  auto r = run_boram({"fit", "drop-weight", log, "--plot", dir.file("d.svg")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto s = check_svg(read_text(dir.file("d.svg")));
  ASSERT_TRUE(s.well_formed) << s.error;
  expect_text_laid_out(s);
  EXPECT_EQ(s.data_plots(), 5u);  // angle: data, model; rate: data, model; residuals
  EXPECT_EQ(s.named("encoder angle (measured)").size(), 1u);
  EXPECT_EQ(s.named("fitted model (eqs. 23-25)").size(), 1u);
  EXPECT_EQ(s.named("fitted model: slopes a1, a2").size(), 1u);
  EXPECT_TRUE(any_title_starts_with(s, "measured ("));
  EXPECT_TRUE(any_title_starts_with(s, "measured − model"));
  EXPECT_GT(s.named("encoder angle (measured)")[0].markers, 1000);
  for (const char* text : {"release", "detach", "stop", "drop.csv", "time t [s]",
                           "wheel angle θ [rad]", "wheel rate ω [rad/s]", "residual [counts]"}) {
    EXPECT_TRUE(s.has_text(text)) << text;
  }
}

TEST(FiguresCli, TorqueSpeedPlotHasOneSpinUpAndOneLinePerCurve) {
  TempDir dir;
  std::string log = synth(dir, "torque-speed-31370.toml", "ts.csv");
  auto r = run_boram({"fit", "torque-speed", log, "--params", source_path(kPaperRobot), "--json",
                      "--plot", dir.file("t.svg")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::size_t curves = nlohmann::json::parse(r.out)["curves"].size();
  ASSERT_GE(curves, 2u);
  auto s = check_svg(read_text(dir.file("t.svg")));
  ASSERT_TRUE(s.well_formed) << s.error;
  expect_text_laid_out(s);
  // Per curve: measured points and fitted spin-up (panel a), its line (panel b).
  EXPECT_EQ(s.data_plots(), 3 * curves);
  std::size_t spinups = 0, lines = 0;
  any_title_starts_with(s, "duty ", &spinups);
  for (const auto& p : s.plots) lines += !p.legend && p.title.find(": K ") != std::string::npos;
  EXPECT_EQ(lines, curves);
  EXPECT_EQ(spinups, curves);  // the fitted spin-ups are named "duty ..."
  EXPECT_TRUE(s.has_text("(ref.)"));
}

// fit motor --plot: per PWM frequency the model's steady speed, the ideal
// drive's and the measured steady speeds; the voltages at rest and running
// beside duty x supply.
TEST(FiguresCli, FitMotorPlotShowsTheDriveAgainstTheIdealOne) {
  TempDir dir;
  auto r = run_boram({"fit", "motor", source_path("datasets/boram-paper/torque-speed-31370.csv"),
                      "--params", source_path(kPaperRobot), "--plot", dir.file("m.svg")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto s = check_svg(read_text(dir.file("m.svg")));
  ASSERT_TRUE(s.well_formed) << s.error;
  expect_text_laid_out(s);
  EXPECT_EQ(s.data_plots(), 6u);
  for (const char* title : {"model, 31370 Hz", "ideal drive fitted, 31370 Hz", "measured, 31370 Hz",
                            "duty x supply (the paper's eq. 26)", "at rest, 31370 Hz",
                            "at the steady speed, 31370 Hz"}) {
    EXPECT_TRUE(s.has_text(title)) << title;
  }
  EXPECT_TRUE(s.has_text("dead band: duty"));
}

TEST(FiguresCli, ComparePwmPlotShowsEveryFrequencyAndItsSpread) {
  TempDir dir;
  std::string a = synth(dir, "torque-speed-31370.toml", "a.csv");
  std::string b = synth(dir, "torque-speed-3921.toml", "b.csv");
  auto r = run_boram({"compare-pwm", a, b, "--params", source_path(kPaperRobot), "--json", "--plot",
                      dir.file("c.svg")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  auto s = check_svg(read_text(dir.file("c.svg")));
  ASSERT_TRUE(s.well_formed) << s.error;
  expect_text_laid_out(s);
  std::size_t slope_series = 0;
  for (const auto& p : s.plots)
    slope_series += !p.legend && p.title.find(" Hz: spread ") != std::string::npos;
  EXPECT_EQ(slope_series, j["frequencies"].size());
  std::size_t lines = 0;
  for (const auto& f : j["frequencies"]) lines += f["curves"].size();
  std::size_t duty_lines = 0;
  any_title_starts_with(s, "duty ", &duty_lines);
  EXPECT_EQ(duty_lines, lines);
  int recommended = 0;
  for (const std::string& t : s.texts) recommended += t.find("(recommended)") != std::string::npos;
  EXPECT_EQ(recommended, 1);
  EXPECT_TRUE(s.has_text("slope spread"));
}

TEST(FiguresCli, SimulatePlotShowsStatesVoltageAndLimits) {
  TempDir dir;
  auto r = run_boram({"simulate", source_path(kPaperRobot), "--json", "--plot", dir.file("s.svg")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto s = check_svg(read_text(dir.file("s.svg")));
  ASSERT_TRUE(s.well_formed) << s.error;
  expect_text_laid_out(s);
  for (const char* name : {"x (true)", "reference x_ref", "θ", "v (both motors)"}) {
    EXPECT_EQ(s.named(name).size(), 1u) << name;
  }
  EXPECT_TRUE(s.has_text("supply limit ±9 V"));
  EXPECT_TRUE(s.has_text("stayed up"));
  EXPECT_TRUE(s.has_text("x_ref step"));
}

TEST(FiguresCli, KalmanPlotShowsTheThreeAnglesAndTheBias) {
  TempDir dir;
  auto r = run_boram({"kalman", source_path("datasets/boram-paper/imu.csv"), "--json", "--plot",
                      dir.file("k.svg")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto s = check_svg(read_text(dir.file("k.svg")));
  ASSERT_TRUE(s.well_formed) << s.error;
  expect_text_laid_out(s);
  for (const char* name :
       {"accelerometer (eq. 21)", "gyro integrated", "Kalman filter", "filter's bias estimate"}) {
    EXPECT_EQ(s.named(name).size(), 1u) << name;
  }
  EXPECT_TRUE(any_title_starts_with(s, "stillest stretch"));
  EXPECT_TRUE(s.has_text("Q_gyro 0.003"));
}

TEST(FiguresCli, SimulatePlotShadesSaturationWhenTheVoltageClips) {
  TempDir dir;
  // A weak supply makes the paper's scenario clip.
  testing::write_text(dir.file("weak.toml"),
                      "format = \"boram-params/1\"\n[drive]\nsupply_V = 3.0\n");
  auto r = run_boram({"simulate", source_path(kPaperRobot), dir.file("weak.toml"), "--json",
                      "--plot", dir.file("s.svg")});
  ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 1) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  auto s = check_svg(read_text(dir.file("s.svg")));
  ASSERT_TRUE(s.well_formed) << s.error;
  ASSERT_GT(j["saturation_fraction"].get<double>(), 0) << "the scenario should clip at 3 V";
  EXPECT_TRUE(any_title_starts_with(s, "saturated ("));
}

}  // namespace figures_cli_test
}  // namespace boram
