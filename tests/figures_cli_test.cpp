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
namespace {

using testing::check_svg;
using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";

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

}  // namespace
}  // namespace boram
