// The figure layer (present/plot.hpp) against gnuplot itself: the SVG it draws is
// well-formed XML holding exactly the series, labels and markers described;
// PNG has the requested size; failures leave no file behind.
#include "present/plot.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "svg_check.hpp"

namespace boram {
namespace plot_test {

using testing::check_svg;
using testing::read_text;
using testing::TempDir;
using testing::write_text;

// Sets PATH for the life of the object (to hide gnuplot).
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

plot::Figure sample_figure() {
  plot::Figure f;
  f.title = "synthetic: sample.csv";
  plot::Panel a;
  a.title = "first panel";
  a.x = {"time", "s", std::nullopt, std::nullopt, false};
  a.y = {"wheel angle", "rad", std::nullopt, std::nullopt, false};
  plot::Series alpha{"alpha", {}, {}, plot::Style::kLine, "", 1.5};
  for (int i = 0; i < 100; ++i) {
    alpha.x.push_back(0.01 * i);
    alpha.y.push_back(std::sin(0.1 * i));
  }
  plot::Series beta{"beta",
                    {0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7},
                    {0, 1, 0, 1, 0, 1, 0},
                    plot::Style::kPoints,
                    plot::colour::kVermillion,
                    1.5};
  plot::Series unnamed{"", {0, 1}, {-1, -1}, plot::Style::kDashed, "", 1};
  a.series = {alpha, beta, unnamed};
  a.vlines.push_back({0.25, "release", plot::colour::kGreen});
  a.hlines.push_back({0.9, "limit", plot::colour::kGrey});
  a.bands.push_back({0.6, 0.7});
  a.bands_name = "saturated";
  a.notes.push_back({"a note", 0.05, 0.9});
  plot::Panel b;
  b.title = "second panel";
  b.x = {"time", "s", 0.0, 1.0, false};
  b.y = {"voltage", "V", std::nullopt, std::nullopt, false};
  b.series.push_back({"gamma", {0, 0.5, 1}, {1, 2, 3}, plot::Style::kSteps, "", 1.5});
  f.panels = {a, b};
  return f;
}

TEST(Plot, SvgIsWellFormedAndHoldsEverySeriesLabelAndMarker) {
  std::string svg = plot::render(sample_figure(), plot::Format::kSvg, "sample.svg");
  auto s = check_svg(svg);
  ASSERT_TRUE(s.well_formed) << s.error;
  EXPECT_EQ(s.root, "svg");
  EXPECT_EQ(s.width, "900");
  EXPECT_EQ(s.height, "600");
  // Plots of panel a: alpha, beta, the unnamed line, the bands' legend entry; panel b: gamma.
  ASSERT_EQ(s.data_plots(), 5u);
  EXPECT_EQ(s.plots[0].id, "gnuplot_plot_1a");
  ASSERT_EQ(s.named("alpha").size(), 1u);
  EXPECT_GE(s.named("alpha")[0].paths, 1);
  ASSERT_EQ(s.named("beta").size(), 1u);
  EXPECT_EQ(s.named("beta")[0].markers, 7);
  EXPECT_EQ(s.named("saturated").size(), 1u);
  ASSERT_EQ(s.named("gamma").size(), 1u);
  EXPECT_EQ(s.named("gamma")[0].id, "gnuplot_plot_1b");
  for (const char* text :
       {"synthetic: sample.csv", "first panel", "second panel", "time [s]", "wheel angle [rad]",
        "voltage [V]", "release", "limit", "a note", "alpha", "beta", "gamma", "saturated"}) {
    EXPECT_TRUE(s.has_text(text)) << text;
  }
}

TEST(Plot, NamesNeedNoEscapingFromTheCaller) {
  plot::Figure f = sample_figure();
  f.title = "it's <odd> & \"quoted\"";
  f.panels[0].series[0].name = "o'clock <&>";
  auto s = check_svg(plot::render(f, plot::Format::kSvg, "odd.svg"));
  ASSERT_TRUE(s.well_formed) << s.error;
  EXPECT_EQ(s.named("o'clock <&>").size(), 1u);
  EXPECT_TRUE(s.has_text("it's <odd> & \"quoted\""));
}

TEST(Plot, PanelsWithoutDataStillDraw) {
  plot::Figure f;
  f.title = "empty";
  plot::Panel p;
  p.x = {"time", "s", std::nullopt, std::nullopt, false};
  p.y = {"angle", "rad", std::nullopt, std::nullopt, false};
  p.series.push_back({"all NaN", {std::nan(""), 1}, {1, std::nan("")}, plot::Style::kLine, "", 1});
  f.panels = {p};
  auto s = check_svg(plot::render(f, plot::Format::kSvg, "empty.svg"));
  ASSERT_TRUE(s.well_formed) << s.error;
  EXPECT_TRUE(s.has_text("no data"));
  EXPECT_TRUE(s.named("all NaN").empty());
}

TEST(Plot, PngHasTheRequestedSize) {
  plot::Figure f = sample_figure();
  f.width_px = 800;
  f.height_px = 500;
  std::string png = plot::render(f, plot::Format::kPng, "sample.png");
  ASSERT_GT(png.size(), 24u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(png.substr(12, 4), "IHDR");
  auto be32 = [&](std::size_t at) {
    return (static_cast<unsigned>(static_cast<unsigned char>(png[at])) << 24) |
           (static_cast<unsigned>(static_cast<unsigned char>(png[at + 1])) << 16) |
           (static_cast<unsigned>(static_cast<unsigned char>(png[at + 2])) << 8) |
           static_cast<unsigned>(static_cast<unsigned char>(png[at + 3]));
  };
  EXPECT_EQ(be32(16), 800u);
  EXPECT_EQ(be32(20), 500u);
}

TEST(Plot, FormatFollowsTheExtension) {
  EXPECT_EQ(plot::format_for_path("a/b/fig.svg"), plot::Format::kSvg);
  EXPECT_EQ(plot::format_for_path("fig.PNG"), plot::Format::kPng);
  EXPECT_EQ(plot::format_for_path("fig.pdf"), plot::Format::kPdf);
  EXPECT_EQ(plot::format_for_path("dir.v2/figure"), plot::Format::kSvg);
  EXPECT_THROW(plot::format_for_path("fig.jpg"), Error);
}

TEST(Plot, WritesTheFileWholeAndMissingGnuplotNamesThePackage) {
  TempDir dir;
  std::string path = dir.file("fig.svg");
  plot::write_figure(sample_figure(), path);
  std::string first = read_text(path);
  ASSERT_TRUE(check_svg(first).well_formed);
  {
    TempDir empty;
    ScopedPath hide(empty.path());
    try {
      plot::write_figure(sample_figure(), path);
      FAIL() << "no error without gnuplot";
    } catch (const Error& e) {
      std::string what = e.what();
      EXPECT_NE(what.find("gnuplot-nox"), std::string::npos) << what;
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
  }
  EXPECT_EQ(read_text(path), first);  // untouched
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 1);  // no temporary file left behind
}

TEST(Plot, ThinningKeepsTheEnvelopeAndTheOrder) {
  plot::Series s;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    s.x.push_back(i * 1e-3);
    s.y.push_back(std::sin(i * 1e-3) + (i == 54321 ? 5.0 : 0.0));
  }
  plot::Series t = plot::thinned(s, 3000);
  EXPECT_LE(t.x.size(), 3000u);
  EXPECT_EQ(*std::max_element(t.y.begin(), t.y.end()), *std::max_element(s.y.begin(), s.y.end()));
  EXPECT_EQ(*std::min_element(t.y.begin(), t.y.end()), *std::min_element(s.y.begin(), s.y.end()));
  EXPECT_TRUE(std::is_sorted(t.x.begin(), t.x.end()));
  plot::Series small{"", {0, 1, 2}, {3, 4, 5}, plot::Style::kLine, "", 1};
  EXPECT_EQ(plot::thinned(small).y, small.y);
}

}  // namespace plot_test
}  // namespace boram
