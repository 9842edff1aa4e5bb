#include "present/plot.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.hpp"
#include "formats/atomic_file.hpp"
#include "present/subprocess.hpp"
#include "present/xml_text.hpp"

namespace boram::plot {
namespace {

const char* const kPalette[] = {colour::kBlue,   colour::kVermillion, colour::kGreen,
                                colour::kPurple, colour::kOrange,     colour::kSky,
                                colour::kBlack,  colour::kYellow};
constexpr std::size_t kPaletteSize = sizeof kPalette / sizeof kPalette[0];

// A gnuplot single-quoted string: '' stands for ', and no other escapes apply.
std::string quoted(const std::string& text) {
  std::string out = "'";
  for (char c : text) {
    if (c == '\'') {
      out += "''";
    } else if (c == '\n' || c == '\r') {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out + "'";
}

std::string number(double v) { return fmt::format("{:.10g}", v); }

std::size_t characters(const std::string& s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xC0) != 0x80;
  return n;
}

// `text` broken at blanks into lines of at most `max_chars` characters (a
// longer word keeps a line of its own).
std::vector<std::string> wrapped(const std::string& text, std::size_t max_chars) {
  std::vector<std::string> lines;
  std::string line;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find(' ', start);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(start, end - start);
    if (!word.empty()) {
      if (!line.empty() && characters(line) + 1 + characters(word) > max_chars) {
        lines.push_back(line);
        line.clear();
      }
      line += (line.empty() ? "" : " ") + word;
    }
    start = end + 1;
  }
  if (!line.empty() || lines.empty()) lines.push_back(line);
  return lines;
}

// Lines as one gnuplot double-quoted string (\n between them; backslashes
// and double quotes escaped).
std::string quoted_lines(const std::vector<std::string>& lines) {
  std::string out = "\"";
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (i > 0) out += "\\n";
    for (char c : lines[i]) {
      if (c == '\\' || c == '"') {
        out += '\\';
        out += c;
      } else if (c == '\n' || c == '\r') {
        out += ' ';
      } else {
        out += c;
      }
    }
  }
  return out + "\"";
}

bool has_finite_point(const Series& s) {
  std::size_t n = std::min(s.x.size(), s.y.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) return true;
  }
  return false;
}

std::string with_clause(const Series& s, const std::string& col) {
  std::string lc = fmt::format("lc rgb {}", quoted(col));
  switch (s.style) {
    case Style::kLine:
      return fmt::format("with lines {} lw {}", lc, number(s.width));
    case Style::kDashed:
      return fmt::format("with lines {} lw {} dt 2", lc, number(s.width));
    case Style::kPoints:
      return fmt::format("with points {} pt 7 ps {}", lc, number(0.3 * s.width));
    case Style::kCircles:
      return fmt::format("with points {} pt 6 ps {} lw 1.5", lc, number(1.2 * s.width));
    case Style::kCrosses:
      return fmt::format("with points {} pt 2 ps {} lw 1.5", lc, number(1.2 * s.width));
    case Style::kLinePoints:
      return fmt::format("with linespoints {} lw {} pt 7 ps 0.5", lc, number(s.width));
    case Style::kSteps:
      return fmt::format("with steps {} lw {}", lc, number(s.width));
    case Style::kImpulses:
      return fmt::format("with impulses {} lw {}", lc, number(s.width));
  }
  return "with lines";
}

std::string range(const Axis& a) {
  auto end = [](const std::optional<double>& v) {
    return v && std::isfinite(*v) ? number(*v) : std::string("*");
  };
  return fmt::format("[{}:{}]", end(a.min), end(a.max));
}

// The plots of one panel in gnuplot's order, with the names their SVG groups
// get (gnuplot numbers every plot of a panel, titled or not).
struct PanelPlots {
  std::vector<std::string> clauses;
  std::vector<std::string> names;
};

PanelPlots panel_plots(const Panel& p, std::size_t panel_index, const std::string& data_dir,
                       std::size_t& palette_next) {
  PanelPlots out;
  std::string file = quoted(fmt::format("{}/panel{}.dat", data_dir, panel_index));
  for (std::size_t i = 0; i < p.series.size(); ++i) {
    const Series& s = p.series[i];
    std::string col = s.colour;
    if (col.empty()) col = kPalette[palette_next++ % kPaletteSize];
    if (!has_finite_point(s)) continue;
    std::string title = s.name.empty() ? "notitle" : "title " + quoted(s.name);
    out.clauses.push_back(
        fmt::format("{} index {} using 1:2 {} {}", file, i, with_clause(s, col), title));
    out.names.push_back(s.name);
  }
  if (!p.bands.empty() && !p.bands_name.empty()) {
    out.clauses.push_back(
        fmt::format("keyentry with boxes fs transparent solid 0.18 noborder fc rgb {} title {}",
                    quoted(p.bands_colour), quoted(p.bands_name)));
    out.names.push_back(p.bands_name);
  }
  return out;
}

// The base font size of each terminal (points for the cairo terminals, pixels
// for SVG): about 15 px on a 900 x 600 figure, legible on screen and in print.
int base_font(Format format) {
  switch (format) {
    case Format::kSvg:
      return 14;
    case Format::kPng:
      return 11;
    case Format::kPdf:
      return 9;
  }
  return 12;
}

// Where the panel's text lies, in panel fractions: its notes, each vertical
// line's label (at the top, right of the line) and each horizontal line's
// label (at the left, under the line).
std::vector<Note> text_in_panel(const Panel& p, double x0, double x1, double y0, double y1) {
  std::vector<Note> text = p.notes;
  for (const VerticalLine& v : p.vlines) {
    if (std::isfinite(v.x) && !v.label.empty()) {
      text.push_back({v.label, (v.x - x0) / (x1 - x0) + 0.01, 0.96});
    }
  }
  for (const HorizontalLine& hl : p.hlines) {
    if (std::isfinite(hl.y) && !hl.label.empty()) {
      text.push_back({hl.label, 0.01, (hl.y - y0) / (y1 - y0) - 0.04});
    }
  }
  return text;
}

// The corner of the panel where a legend of the panel's named series covers
// the fewest samples, estimated in data coordinates from the series' extent
// (or the fixed axis ranges).
std::string auto_key(const Panel& p) {
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  std::size_t rows = 0, longest = 0;
  for (const Series& s : p.series) {
    if (!s.name.empty() && has_finite_point(s)) {
      ++rows;
      longest = std::max(longest, s.name.size());
    }
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  if (!p.bands.empty() && !p.bands_name.empty()) ++rows;
  if (p.x.min) x0 = *p.x.min;
  if (p.x.max) x1 = *p.x.max;
  if (p.y.min) y0 = *p.y.min;
  if (p.y.max) y1 = *p.y.max;
  if (!(x1 > x0) || !(y1 > y0) || p.x.log || p.y.log) return "top right";
  // The key's size as a fraction of the panel: about 0.55 em per character
  // on a panel some 50 em wide, and 1.2 em per row on a panel some 12 em high.
  double w = std::min(0.9, (4.0 + 0.55 * static_cast<double>(longest)) / 50.0);
  double h = std::min(0.9, (0.6 + 1.2 * static_cast<double>(rows)) / 12.0);
  struct Corner {
    const char* name;
    double fx, fy;  // the key's lower-left corner in panel fractions
  };
  const Corner corners[] = {{"top right", 1 - w, 1 - h},
                            {"top left", 0, 1 - h},
                            {"top center", 0.5 - w / 2, 1 - h},
                            {"bottom right", 1 - w, 0},
                            {"bottom left", 0, 0}};
  const std::vector<Note> text = text_in_panel(p, x0, x1, y0, y1);
  const char* best = "top right";
  std::size_t best_count = SIZE_MAX;
  for (const Corner& c : corners) {
    std::size_t count = 0;
    for (const Series& s : p.series) {
      std::size_t n = std::min(s.x.size(), s.y.size());
      // Lines hide more than their samples: count them densely.
      for (std::size_t i = 0; i < n; ++i) {
        double fx = (s.x[i] - x0) / (x1 - x0), fy = (s.y[i] - y0) / (y1 - y0);
        if (fx >= c.fx && fx <= c.fx + w && fy >= c.fy && fy <= c.fy + h) ++count;
        if (i + 1 < n && (s.style == Style::kLine || s.style == Style::kDashed ||
                          s.style == Style::kLinePoints || s.style == Style::kSteps)) {
          for (int k = 1; k < 8; ++k) {
            double a = k / 8.0;
            double mx = ((1 - a) * s.x[i] + a * s.x[i + 1] - x0) / (x1 - x0);
            double my = ((1 - a) * s.y[i] + a * s.y[i + 1] - y0) / (y1 - y0);
            if (mx >= c.fx && mx <= c.fx + w && my >= c.fy && my <= c.fy + h) ++count;
          }
        }
      }
    }
    // Text (notes, and the labels of vertical and horizontal lines): a key
    // over any of it is worse than over any number of points.
    for (const Note& note : text) {
      double nw = 0.55 * static_cast<double>(note.text.size()) / 50.0;
      bool apart = note.x > c.fx + w || note.x + nw < c.fx || note.y - 0.06 > c.fy + h ||
                   note.y + 0.06 < c.fy;
      if (!apart) count += 1000000;
    }
    if (count < best_count) {
      best_count = count;
      best = c.name;
    }
  }
  return best;
}

std::string terminal(Format format, const Figure& f) {
  switch (format) {
    case Format::kSvg:
      return fmt::format(
          "set terminal svg size {},{} font 'Sans,{}' noenhanced background '#ffffff' "
          "linewidth 1",
          f.width_px, f.height_px, base_font(format));
    case Format::kPng:
      return fmt::format(
          "set terminal pngcairo size {},{} font 'Sans,{}' noenhanced background '#ffffff'",
          f.width_px, f.height_px, base_font(format));
    case Format::kPdf:
      return fmt::format("set terminal pdfcairo size {}in,{}in font 'Sans,{}' noenhanced",
                         number(f.width_px / 100.0), number(f.height_px / 100.0),
                         base_font(format));
  }
  return "";
}

std::vector<std::vector<std::string>> all_plot_names(const Figure& f, const std::string& dir) {
  std::vector<std::vector<std::string>> names;
  std::size_t next = 0;
  for (std::size_t i = 0; i < f.panels.size(); ++i) {
    names.push_back(panel_plots(f.panels[i], i, dir, next).names);
  }
  return names;
}

// gnuplot's SVG titles each plot's group "gnuplot_plot_<n><panel letter>";
// put the series' names there (a tooltip in browsers, and what tests count),
// and the figure's title in place of "Gnuplot". An opaque key makes gnuplot
// draw the legend's samples again in a second group of the same id: those
// become "<id>_key", titled "legend: <name>", so that ids stay unique.
std::string name_svg_groups(std::string svg, const Figure& f,
                            const std::vector<std::vector<std::string>>& names) {
  auto at = svg.find("<title>Gnuplot</title>");
  if (at != std::string::npos) {
    svg.replace(at, 23, "<title>" + xml_escaped(f.title) + "</title>");
  }
  for (std::size_t p = 0; p < names.size() && p < 26; ++p) {
    for (std::size_t k = 0; k < names[p].size(); ++k) {
      std::string id = fmt::format("gnuplot_plot_{}{}", k + 1, static_cast<char>('a' + p));
      std::string from = fmt::format("<g id=\"{}\" ><title>{}</title>", id, id);
      std::string name = names[p][k].empty() ? id : xml_escaped(names[p][k]);
      bool first = true;
      for (std::size_t pos = svg.find(from); pos != std::string::npos;
           pos = svg.find(from, pos + 1)) {
        std::string to = first
                             ? fmt::format("<g id=\"{}\" ><title>{}</title>", id, name)
                             : fmt::format("<g id=\"{}_key\" ><title>legend: {}</title>", id, name);
        svg.replace(pos, from.size(), to);
        first = false;
      }
    }
  }
  return svg;
}

// Runs `program args...` with stdin and stdout on /dev/null; returns the exit
// status (128 + signal when killed) and fills `err` with its stderr.
int run(const std::string& program, const std::vector<std::string>& args, std::string& err) {
  SpawnOptions o;
  o.in = ChildStream::kNull;
  o.out = ChildStream::kNull;
  o.err = ChildStream::kPipe;
  Child::Output r = Child::spawn(program, args, o).communicate();
  err = std::move(r.err);
  return r.exit_code;
}

// The most telling line of gnuplot's stderr: the one naming the script line,
// else the last non-empty one.
std::string first_error_line(const std::string& err) {
  std::stringstream in(err);
  std::string line, last;
  while (std::getline(in, line)) {
    if (line.find(" line ") != std::string::npos && line.find(':') != std::string::npos) {
      return line;
    }
    if (line.find_first_not_of(" \t^") != std::string::npos) last = line;
  }
  return last.empty() ? "no message" : last;
}

class TempFolder {
 public:
  TempFolder() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "boram-plot-XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) {
      throw Error(
          fmt::format("cannot create a temporary folder for gnuplot: {}", std::strerror(errno)));
    }
    path_ = tmpl;
    keep_ = std::getenv("BORAM_KEEP_PLOT_FILES") != nullptr;
  }
  ~TempFolder() {
    if (keep_) {
      fmt::print(stderr, "plot: kept gnuplot script and data in {}\n", path_);
      return;
    }
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  bool keep_ = false;
};

void write_plain(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out.flush()) throw Error(fmt::format("{}: cannot write", path));
}

}  // namespace

std::string Axis::label() const {
  if (unit.empty()) return quantity;
  return fmt::format("{} [{}]", quantity, unit);
}

std::string panel_data(const Panel& panel) {
  std::string out;
  for (std::size_t i = 0; i < panel.series.size(); ++i) {
    const Series& s = panel.series[i];
    if (i > 0) out += "\n\n";
    out += fmt::format("# series {}: {}\n", i, s.name);
    std::size_t n = std::min(s.x.size(), s.y.size());
    if (n == 0) out += "NaN NaN\n";
    for (std::size_t k = 0; k < n; ++k) {
      out += fmt::format("{} {}\n", std::isfinite(s.x[k]) ? number(s.x[k]) : "NaN",
                         std::isfinite(s.y[k]) ? number(s.y[k]) : "NaN");
    }
  }
  if (panel.series.empty()) out += "NaN NaN\n";
  return out;
}

std::string gnuplot_script(const Figure& f, Format format, const std::string& data_dir,
                           const std::string& output) {
  std::size_t n_panels = std::max<std::size_t>(f.panels.size(), 1);
  int columns = std::max(1, std::min(f.columns, static_cast<int>(n_panels)));
  int rows = static_cast<int>((n_panels + static_cast<std::size_t>(columns) - 1) /
                              static_cast<std::size_t>(columns));
  bool panel_titles = std::any_of(f.panels.begin(), f.panels.end(),
                                  [](const Panel& p) { return !p.title.empty(); });
  double w = f.width_px, h = f.height_px;
  // Margins and spacing in screen fractions, from sizes in ems (about 15 px
  // in every format) that hold the tic labels and axis labels (on the left,
  // tic labels of six characters, "-1.484", and the rotated y label beside
  // them inside the picture).
  const double em = 15;
  double left = 7.0 * em / w, right = 1 - 1.6 * em / w, bottom = 4.8 * em / h;
  double space_x = 6.6 * em / w;
  // Titles wider than their room are broken into lines (a character of
  // the title fonts is at most about 0.6 em wide): the figure's across the
  // picture, a panel's across its panel.
  const auto chars_in = [&](double px) {
    return static_cast<std::size_t>(std::max(10.0, px / (0.6 * em)));
  };
  const std::vector<std::string> title_lines = wrapped(f.title, chars_in(w - 2 * em));
  const double panel_px = ((right - left) * w - (columns - 1) * space_x * w) / columns;
  std::size_t panel_title_lines = 1;
  for (const Panel& p : f.panels) {
    panel_title_lines = std::max(panel_title_lines, wrapped(p.title, chars_in(panel_px)).size());
  }
  const double extra_title = 1.6 * static_cast<double>(title_lines.size() - 1);
  const double extra_panel_title = 1.5 * static_cast<double>(panel_title_lines - 1);
  double top = 1 - ((f.title.empty() ? 1 : 3.0 + extra_title) +
                    (panel_titles ? 2.3 + extra_panel_title : 0)) *
                       em / h;
  // Between stacked panels: the x tic labels and the x label below, and the
  // next panel's title above (its line of text and the gap under it).
  double space_y = (4.9 + (panel_titles ? 2.9 + extra_panel_title : 0)) * em / h;
  const int font = base_font(format);
  const std::string small_font = fmt::format("font ',{}'", font - 2);

  std::string s;
  s += "# boram figure: gnuplot script (data in panel<N>.dat beside it)\n";
  s += "set encoding utf8\n";
  s += terminal(format, f) + "\n";
  s += "set output " + quoted(output) + "\n";
  s += fmt::format("set multiplot layout {},{} rowsfirst title {} font ',{}' ", rows, columns,
                   quoted_lines(title_lines), font + 2);
  s += fmt::format("margins {},{},{},{} spacing {},{}\n", number(left), number(right),
                   number(bottom), number(top), number(space_x), number(space_y));
  s += "set grid back lc rgb '#d4d4d4' lw 1 dt 1\n";
  s += "set border 3 back lc rgb '#444444'\n";
  s += "set tics nomirror out scale 0.6\n";
  s += "set mxtics\nset mytics\n";

  std::size_t palette_next = 0;
  for (std::size_t i = 0; i < f.panels.size(); ++i) {
    const Panel& p = f.panels[i];
    s += fmt::format("\n# panel {}: {}\n", i, p.title);
    s += "unset arrow\nunset label\nunset object\nunset logscale\nset size noratio\n";
    s += fmt::format("set title {} font ',{}'\n",
                     quoted_lines(wrapped(p.title, chars_in(panel_px))), font + 1);
    s += "set xlabel " + quoted(p.x.label()) + "\n";
    s += "set ylabel " + quoted(p.y.label()) + "\n";
    s += "set xrange " + range(p.x) + "\nset yrange " + range(p.y) + "\n";
    if (p.x.log) s += "set logscale x\n";
    if (p.y.log) s += "set logscale y\n";
    if (p.equal_aspect) s += "set size ratio -1\n";
    // A key with no entry would be an empty box.
    const bool named =
        std::any_of(p.series.begin(), p.series.end(),
                    [](const Series& x) { return !x.name.empty() && has_finite_point(x); }) ||
        (!p.bands.empty() && !p.bands_name.empty());
    if (p.key == "off" || !named) {
      s += "unset key\n";
    } else {
      s += "set key " + (p.key == "auto" ? auto_key(p) : p.key) +
           " Left reverse opaque box lc rgb '#bbbbbb' samplen 2 spacing 1.1 width 1 height 0.3\n";
    }
    int tag = 1;
    for (const VerticalLine& v : p.vlines) {
      if (!std::isfinite(v.x)) continue;
      s += fmt::format(
          "set arrow {} from first {}, graph 0 to first {}, graph 1 nohead lc rgb {} lw 1.2 dt 3 "
          "front\n",
          tag, number(v.x), number(v.x), quoted(v.colour));
      s += fmt::format(
          "set label {} {} at first {}, graph 0.96 offset 0.4,0 left front textcolor rgb {} {}\n",
          tag, quoted(v.label), number(v.x), quoted(v.colour), small_font);
      ++tag;
    }
    for (const HorizontalLine& hl : p.hlines) {
      if (!std::isfinite(hl.y)) continue;
      s += fmt::format(
          "set arrow {} from graph 0, first {} to graph 1, first {} nohead lc rgb {} lw 1.2 dt 3 "
          "front\n",
          tag, number(hl.y), number(hl.y), quoted(hl.colour));
      s += fmt::format(
          "set label {} {} at graph 0.01, first {} offset 0,-0.6 left front textcolor rgb {} {}\n",
          tag, quoted(hl.label), number(hl.y), quoted(hl.colour), small_font);
      ++tag;
    }
    for (const Note& n : p.notes) {
      s += fmt::format("set label {} {} at graph {}, graph {} left front {} boxed\n", tag,
                       quoted(n.text), number(n.x), number(n.y), small_font);
      ++tag;
    }
    if (!p.notes.empty()) s += "set style textbox opaque noborder\n";
    int obj = 1;
    for (const Band& b : p.bands) {
      if (!std::isfinite(b.x0) || !std::isfinite(b.x1)) continue;
      s += fmt::format(
          "set object {} rect from first {}, graph 0 to first {}, graph 1 behind fc rgb {} fs "
          "transparent solid 0.18 noborder\n",
          obj++, number(b.x0), number(b.x1), quoted(p.bands_colour));
    }
    PanelPlots plots = panel_plots(p, i, data_dir, palette_next);
    if (plots.clauses.empty()) {
      if (!p.x.min || !p.x.max) s += "set xrange [0:1]\n";
      if (!p.y.min || !p.y.max) s += "set yrange [0:1]\n";
      s += "set label 999 'no data' at graph 0.5, graph 0.5 center\n";
      s += "plot NaN notitle\n";
      continue;
    }
    s += "plot ";
    for (std::size_t k = 0; k < plots.clauses.size(); ++k) {
      if (k > 0) s += ", \\\n     ";
      s += plots.clauses[k];
    }
    s += "\n";
  }
  if (f.panels.empty()) {
    s += "set xrange [0:1]\nset yrange [0:1]\nplot NaN notitle\n";
  }
  s += "unset multiplot\nunset output\n";
  return s;
}

std::string render(const Figure& figure, Format format, const std::string& what) {
  std::optional<std::string> gnuplot = find_on_path("gnuplot");
  if (!gnuplot) {
    throw Error(fmt::format(
        "{}: cannot draw the figure: gnuplot is not installed (not found on PATH); install "
        "the Debian package gnuplot-nox (apt-get install gnuplot-nox)",
        what));
  }
  TempFolder dir;
  const char* ext = format == Format::kSvg ? "svg" : format == Format::kPng ? "png" : "pdf";
  std::string output = fmt::format("{}/figure.{}", dir.path(), ext);
  for (std::size_t i = 0; i < figure.panels.size(); ++i) {
    write_plain(fmt::format("{}/panel{}.dat", dir.path(), i), panel_data(figure.panels[i]));
  }
  std::string script_path = dir.path() + "/figure.gp";
  write_plain(script_path, gnuplot_script(figure, format, dir.path(), output));
  std::string err;
  int status = run(*gnuplot, {script_path}, err);
  if (status != 0) {
    throw Error(
        fmt::format("{}: gnuplot failed (exit {}): {}", what, status, first_error_line(err)));
  }
  std::error_code ec;
  if (!std::filesystem::exists(output, ec) || std::filesystem::file_size(output, ec) == 0) {
    throw Error(fmt::format("{}: gnuplot wrote no figure: {}", what, first_error_line(err)));
  }
  std::string bytes = read_file(output);
  if (format == Format::kSvg)
    bytes = name_svg_groups(bytes, figure, all_plot_names(figure, dir.path()));
  return bytes;
}

void write_figure(const Figure& figure, const std::string& path) {
  Format format = format_for_path(path);
  write_file_atomically(path, render(figure, format, path));
}

Series thinned(Series s, std::size_t max_points) {
  std::size_t n = std::min(s.x.size(), s.y.size());
  if (max_points < 4 || n <= max_points) return s;
  std::size_t buckets = max_points / 2;
  Series out = s;
  out.x.clear();
  out.y.clear();
  for (std::size_t b = 0; b < buckets; ++b) {
    std::size_t lo = b * n / buckets, hi = (b + 1) * n / buckets;
    std::size_t imin = lo, imax = lo;
    bool gap = false;
    for (std::size_t k = lo; k < hi; ++k) {
      if (!std::isfinite(s.y[k]) || !std::isfinite(s.x[k])) {
        gap = true;
        continue;
      }
      if (!std::isfinite(s.y[imin]) || s.y[k] < s.y[imin]) imin = k;
      if (!std::isfinite(s.y[imax]) || s.y[k] > s.y[imax]) imax = k;
    }
    std::size_t first = std::min(imin, imax), second = std::max(imin, imax);
    if (std::isfinite(s.y[first]) && std::isfinite(s.x[first])) {
      out.x.push_back(s.x[first]);
      out.y.push_back(s.y[first]);
    }
    if (second != first && std::isfinite(s.y[second]) && std::isfinite(s.x[second])) {
      out.x.push_back(s.x[second]);
      out.y.push_back(s.y[second]);
    }
    if (gap) {  // keep a break in the line where the data had one
      out.x.push_back(std::nan(""));
      out.y.push_back(std::nan(""));
    }
  }
  return out;
}

}  // namespace boram::plot
