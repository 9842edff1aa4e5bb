// A small figure layer over gnuplot (Debian package gnuplot-nox). A Figure
// describes panels of named series with quantities and units on their axes;
// rendering writes a gnuplot script and its data to a temporary folder, runs
// gnuplot (fork/exec, no shell) and returns the picture. Figures are SVG by
// default, PNG or PDF by the output file's extension, about 900 x 600 px with
// fonts that stay legible in a browser window and in print.
//
// No math happens here: the figures of each command (present/figures.hpp) are
// built from the command's own result structs.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "formats/figure_file.hpp"

namespace boram::plot {

// Okabe-Ito colours: distinguishable with colour-blindness and in grey print.
namespace colour {
inline constexpr const char* kBlack = "#000000";
inline constexpr const char* kOrange = "#E69F00";
inline constexpr const char* kSky = "#56B4E9";
inline constexpr const char* kGreen = "#009E73";
inline constexpr const char* kYellow = "#F0E442";
inline constexpr const char* kBlue = "#0072B2";
inline constexpr const char* kVermillion = "#D55E00";
inline constexpr const char* kPurple = "#CC79A7";
inline constexpr const char* kGrey = "#999999";
}  // namespace colour

enum class Style {
  kLine,        // solid line
  kDashed,      // dashed line
  kPoints,      // small filled dots
  kCircles,     // open circles (e.g. closed-loop poles)
  kCrosses,     // x markers (e.g. open-loop poles)
  kLinePoints,  // line with filled dots at the samples
  kSteps,       // staircase (sampled signals)
  kImpulses,    // vertical bars from zero (residuals of few samples)
};

struct Series {
  std::string name;          // the legend entry; empty: not in the legend
  std::vector<double> x, y;  // same length; NaN breaks a line
  Style style = Style::kLine;
  std::string colour;  // "#RRGGBB"; empty: the next palette colour
  double width = 1.5;  // line width or point size scale
};

struct Axis {
  std::string quantity;  // "wheel angle"
  std::string unit;      // "rad"; empty for a dimensionless quantity
  std::optional<double> min, max;
  bool log = false;
  // "wheel angle [rad]"
  std::string label() const;
};

// A vertical line at x (an event: release, detach, a step), labelled at the top.
struct VerticalLine {
  double x = 0;
  std::string label;
  std::string colour = colour::kBlack;
};

// A horizontal line at y (a limit: the supply voltage), labelled at the left,
// under the line.
struct HorizontalLine {
  double y = 0;
  std::string label;
  std::string colour = colour::kBlack;
};

// A shaded interval of x (e.g. where the input saturated).
struct Band {
  double x0 = 0, x1 = 0;
};

// Text at a position given in graph coordinates (0..1 across each axis).
struct Note {
  std::string text;
  double x = 0.02, y = 0.95;
};

struct Panel {
  std::string title;  // above the panel; may be empty
  Axis x, y;
  std::vector<Series> series;
  std::vector<VerticalLine> vlines;
  std::vector<HorizontalLine> hlines;
  std::vector<Band> bands;
  std::string bands_name;  // legend entry for the bands
  std::string bands_colour = colour::kVermillion;
  std::vector<Note> notes;
  bool equal_aspect = false;  // one unit of x as long as one unit of y
  // gnuplot key position ("top right", ...), "off", or "auto": the corner
  // where the legend hides the fewest data points.
  std::string key = "auto";
};

struct Figure {
  std::string title;  // names the input file(s)
  std::vector<Panel> panels;
  int columns = 1;  // panels fill rows of `columns`
  int width_px = 900, height_px = 600;
};

// The gnuplot script drawing `figure` into `output`, reading its data from
// the files data_file(i) (one per panel, one block per series) in `data_dir`.
std::string gnuplot_script(const Figure& figure, Format format, const std::string& data_dir,
                           const std::string& output);
// The data file of panel `i` (blocks separated by two blank lines).
std::string panel_data(const Panel& panel);

// Draws the figure with gnuplot and returns the file's bytes. Throws
// boram::Error when gnuplot is not installed (naming the Debian package
// gnuplot-nox) or fails (with its first error line). `what` names the figure
// in messages (usually the output path). With the environment variable
// BORAM_KEEP_PLOT_FILES set, the script and data are kept and their folder is
// printed on stderr.
std::string render(const Figure& figure, Format format, const std::string& what);

// Renders in the format of `path` and writes the file whole or not at all.
void write_figure(const Figure& figure, const std::string& path);

// Helpers for figure builders.
// Thins a long series for drawing: above `max_points` samples, keeps the
// minimum and maximum of each of max_points/2 buckets (in their order), so
// that the envelope of the curve is drawn exactly.
Series thinned(Series s, std::size_t max_points = 3000);

}  // namespace boram::plot
