// Every figure's text kept apart and inside the picture (issue 30, item 12):
// each command's --plot on the bundled data, rendered by gnuplot, and the
// boxes of its text (titles, axis and tic labels, legend entries, notes)
// taken from the positions and font sizes gnuplot's SVG gives
// (tests/svg_check.hpp, text_layout_faults). A stacked panel's x label must
// not run into the next panel's title, a long title must not be cut at the
// picture's edges, and a panel with nothing to name draws no empty legend.
#include <gtest/gtest.h>

#include <optional>
#include <string>
#include <vector>

#include "cli_runner.hpp"
#include "present/plot.hpp"
#include "svg_check.hpp"

namespace boram {
namespace figure_layout_test {

using testing::check_svg;
using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;

std::string data(const std::string& name) { return source_path("datasets/boram-paper/" + name); }

// Runs `args` with --plot FILE.svg and returns the figure's layout faults
// (one line each), or the command's failure.
std::vector<std::string> faults_of(const TempDir& dir, std::vector<std::string> args,
                                   const std::string& name, std::size_t* key_boxes = nullptr) {
  const std::string svg = dir.file(name + ".svg");
  args.push_back("--plot");
  args.push_back(svg);
  const auto r = run_boram(args);
  if (r.exit_code != 0 && r.exit_code != 1)
    return {name + ": exit " + std::to_string(r.exit_code) + ": " + r.err};
  const std::string text = read_text(svg);
  const auto s = check_svg(text);
  if (!s.well_formed) return {name + ": " + s.error};
  if (key_boxes) {
    // An opaque key is a white polygon behind its entries (validate's
    // figure has no boxed notes, the other white polygons gnuplot draws).
    *key_boxes = 0;
    const std::string border = "<polygon fill = '#FFFFFF'";
    for (std::size_t at = text.find(border); at != std::string::npos;
         at = text.find(border, at + 1)) {
      ++*key_boxes;
    }
  }
  std::vector<std::string> out;
  for (const std::string& f : testing::text_layout_faults(s)) out.push_back(name + ": " + f);
  return out;
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += x + "\n";
  return s;
}

TEST(FigureLayout, EveryFiguresTextStaysApartAndInside) {
  TempDir dir;
  const std::string robot = data("robot.toml");
  std::vector<std::string> all;
  auto add = [&all](const std::vector<std::string>& f) {
    all.insert(all.end(), f.begin(), f.end());
  };
  add(faults_of(dir, {"gains", robot}, "gains"));
  add(faults_of(dir, {"fit", "drop-weight", data("drop-weight.csv")}, "drop-weight"));
  add(faults_of(dir, {"fit", "torque-speed", data("torque-speed-31370.csv"), "--params", robot},
                "torque-speed"));
  // fit motor and compare-pwm take seconds: FiguresCli's tests of them check
  // their text with text_layout_faults on the figures they make anyway.
  add(faults_of(dir, {"simulate", robot}, "simulate"));
  add(faults_of(dir, {"kalman", data("imu.csv")}, "kalman"));
  add(faults_of(dir, {"validate", data("validation.csv"), "--params", robot}, "validate"));
  add(faults_of(dir,
                {"fit", "swing", data("swing.csv"), data("swing-added.csv"), "--params", robot},
                "swing"));
  add(faults_of(dir, {"servo", robot, "--controller", "p:2"}, "servo"));
  add(faults_of(dir, {"servo", robot, "--compare", data("servo-p2.csv")}, "servo-compare"));
  EXPECT_TRUE(all.empty()) << joined(all);
}

// A title wider than the picture (fit motor's over three logs named in full
// was cut at both sides) is broken into lines, and the panels make room for
// them; so is a panel's title wider than its panel.
TEST(FigureLayout, ALongTitleIsBrokenIntoLinesThatFit) {
  plot::Figure f;
  f.title =
      "boram fit motor: torque-speed-31370.csv, torque-speed-3921.csv, "
      "torque-speed-31370-backward.csv  (chosen: h-bridge-slow-decay)";
  f.columns = 2;
  for (int i = 0; i < 4; ++i) {
    plot::Panel p;
    p.title = i == 0 ? "a panel title that is much too long for the half of the picture it has "
                       "been given here"
                     : "short";
    p.x = {"time", "s", std::nullopt, std::nullopt, false};
    p.y = {"wheel speed", "rad/s", std::nullopt, std::nullopt, false};
    p.series.push_back({"speed", {0, 1, 2}, {0, 1, 4}, plot::Style::kLine, "", 1.5});
    f.panels.push_back(p);
  }
  const auto s = check_svg(plot::render(f, plot::Format::kSvg, "long.svg"));
  ASSERT_TRUE(s.well_formed) << s.error;
  EXPECT_TRUE(s.has_text("torque-speed-31370-backward.csv"));
  const auto faults = testing::text_layout_faults(s);
  EXPECT_TRUE(faults.empty()) << joined(faults);
}

// validate's residual panel names nothing: it has no legend, where it drew
// an empty key box; its speed panel keeps its legend.
TEST(FigureLayout, APanelWithNothingToNameHasNoLegendBox) {
  TempDir dir;
  std::size_t boxes = 0;
  const auto f =
      faults_of(dir, {"validate", data("validation.csv"), "--params", data("robot.toml")},
                "validate", &boxes);
  EXPECT_EQ(boxes, 1u) << joined(f);
}

}  // namespace figure_layout_test
}  // namespace boram
