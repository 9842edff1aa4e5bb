// Checks a figure as a browser would read it: the SVG must parse as XML
// (expat), and the series it draws are counted from gnuplot's plot groups
// (<g id="gnuplot_plot_N<panel>"> titled with the series' names by
// present/plot.cpp), with the markers each one holds; and where its text
// lies (text_layout_faults: overlapping or clipped text).
#pragma once

#include <expat.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

namespace boram::testing {

struct SvgPlot {
  std::string id;       // gnuplot_plot_2a
  std::string title;    // the series' name (or the id when unnamed)
  int markers = 0;      // <use> elements (points) inside the group
  int paths = 0;        // <path> elements inside the group (lines, legend samples)
  bool legend = false;  // the legend's sample of a plot ("<id>_key")
};

// A text as gnuplot's SVG places it: <g transform="translate(x,y)
// [rotate(270)]" font-size="F" text-anchor="A"><text>...</text></g>. Its box
// is estimated from the font size: 0.55 F a character wide (DejaVu Sans, the
// Sans of Debian's gnuplot, averages 0.52 to 0.64 for letters and digits),
// 0.75 F above the baseline and 0.22 F below where a glyph descends; rotated
// text (the y labels) runs upwards.
struct SvgText {
  std::string text;  // leading and trailing blanks trimmed (tic labels " 0")
  double x = 0, y = 0, font_px = 0;
  std::string anchor = "start";
  bool rotated = false;
  double left = 0, right = 0, top = 0, bottom = 0;  // the box, in px
};

struct SvgSummary {
  bool well_formed = false;
  std::string error;  // expat's message and line when not well formed
  std::string root;   // name of the root element
  std::string width, height;
  std::vector<SvgPlot> plots;
  std::vector<std::string> texts;  // every <text> content, in order
  std::vector<SvgText> placed;     // every text placed by a translate(), with its box
  std::vector<std::string> ids;    // every id attribute, in order
  int svg_elements = 0;            // <svg> elements (figures inlined in a page)

  // The first id that occurs twice, or empty.
  std::string duplicate_id() const {
    std::map<std::string, int> seen;
    for (const std::string& id : ids)
      if (++seen[id] == 2) return id;
    return "";
  }

  // The plots (not legend samples) titled `name`, in order: one per panel
  // drawing the series.
  std::vector<SvgPlot> named(const std::string& name) const {
    std::vector<SvgPlot> out;
    for (const SvgPlot& p : plots)
      if (p.title == name && !p.legend) out.push_back(p);
    return out;
  }
  std::size_t data_plots() const {
    std::size_t n = 0;
    for (const SvgPlot& p : plots) n += p.legend ? 0 : 1;
    return n;
  }
  bool has_text(const std::string& part) const {
    for (const std::string& t : texts)
      if (t.find(part) != std::string::npos) return true;
    return false;
  }
};

namespace detail {
struct SvgState {
  SvgSummary* out = nullptr;
  int depth = 0;
  int plot_depth = -1;  // depth of the open plot group, -1 when none
  bool in_title = false, in_text = false;
  std::string buffer;
  // The innermost group that places text (translate and font-size), if any.
  int text_group_depth = -1;
  SvgText pending;
};

inline std::size_t utf8_length(const std::string& s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xC0) != 0x80;
  return n;
}

inline void finish_box(SvgText& t) {
  const std::size_t a = t.text.find_first_not_of(' ');
  const std::size_t b = t.text.find_last_not_of(' ');
  t.text = a == std::string::npos ? "" : t.text.substr(a, b - a + 1);
  const double length = 0.55 * t.font_px * static_cast<double>(utf8_length(t.text));
  double from = 0;  // along the text's direction, from the anchor
  if (t.anchor == "middle") from = -length / 2;
  if (t.anchor == "end") from = -length;
  // Below the baseline only where a glyph descends (tic labels of digits do not).
  const bool descends = t.text.find_first_of("gjpqy(),;[]{}|_") != std::string::npos;
  const double below = (descends ? 0.22 : 0.02) * t.font_px;
  if (!t.rotated) {
    t.left = t.x + from;
    t.right = t.left + length;
    t.top = t.y - 0.75 * t.font_px;
    t.bottom = t.y + below;
  } else {  // rotate(270): the text runs up the page, its top to the left
    t.bottom = t.y - from;
    t.top = t.bottom - length;
    t.left = t.x - 0.75 * t.font_px;
    t.right = t.x + below;
  }
}

inline void svg_start(void* data, const XML_Char* name, const XML_Char** attrs) {
  auto* s = static_cast<SvgState*>(data);
  ++s->depth;
  std::map<std::string, std::string> a;
  for (int i = 0; attrs[i]; i += 2) a[attrs[i]] = attrs[i + 1];
  std::string n = name;
  if (a.count("id")) s->out->ids.push_back(a["id"]);
  if (n == "svg") ++s->out->svg_elements;
  if (s->depth == 1) {
    s->out->root = n;
    s->out->width = a["width"];
    s->out->height = a["height"];
  }
  if (n == "g" && a["id"].find("gnuplot_plot_") != std::string::npos) {
    const std::string& id = a["id"];
    bool legend = id.size() > 4 && id.compare(id.size() - 4, 4, "_key") == 0;
    s->out->plots.push_back({id, id, 0, 0, legend});
    s->plot_depth = s->depth;
  } else if (s->plot_depth > 0) {
    if (n == "title" && s->depth == s->plot_depth + 1) {
      s->in_title = true;
      s->buffer.clear();
    }
    if (n == "use") ++s->out->plots.back().markers;
    if (n == "path") ++s->out->plots.back().paths;
  }
  if (n == "g" && a.count("transform") && a.count("font-size")) {
    const std::string& tr = a["transform"];
    SvgText t;
    if (std::sscanf(tr.c_str(), "translate(%lf,%lf)", &t.x, &t.y) == 2) {
      t.font_px = std::atof(a["font-size"].c_str());
      t.anchor = a.count("text-anchor") ? a["text-anchor"] : "start";
      t.rotated = tr.find("rotate(270)") != std::string::npos;
      s->pending = t;
      s->text_group_depth = s->depth;
    }
  }
  if (n == "text") {
    s->in_text = true;
    s->buffer.clear();
  }
}

inline void svg_end(void* data, const XML_Char* name) {
  auto* s = static_cast<SvgState*>(data);
  std::string n = name;
  if (s->in_title && n == "title") {
    s->out->plots.back().title = s->buffer;
    s->in_title = false;
  }
  if (s->in_text && n == "text") {
    s->out->texts.push_back(s->buffer);
    s->in_text = false;
    if (s->text_group_depth > 0 && s->depth == s->text_group_depth + 1) {
      SvgText t = s->pending;
      t.text = s->buffer;
      finish_box(t);
      if (!t.text.empty()) s->out->placed.push_back(t);
    }
  }
  if (s->depth == s->text_group_depth) s->text_group_depth = -1;
  if (s->depth == s->plot_depth) s->plot_depth = -1;
  --s->depth;
}

inline void svg_chars(void* data, const XML_Char* text, int len) {
  auto* s = static_cast<SvgState*>(data);
  if (s->in_title || s->in_text) s->buffer.append(text, static_cast<std::size_t>(len));
}
}  // namespace detail

// What is wrong with a figure's text, one line each: two texts whose boxes
// overlap (by more than `slack_px` both ways), and a text not wholly inside
// the picture (width x height). Empty: none.
inline std::vector<std::string> text_layout_faults(const SvgSummary& s, double slack_px = 1.0) {
  std::vector<std::string> faults;
  const double w = std::atof(s.width.c_str()), h = std::atof(s.height.c_str());
  auto where = [](const SvgText& t) {
    char buf[96];
    std::snprintf(buf, sizeof buf, " [%.0f..%.0f x %.0f..%.0f]", t.left, t.right, t.top, t.bottom);
    return "'" + t.text + "'" + buf;
  };
  for (std::size_t i = 0; i < s.placed.size(); ++i) {
    const SvgText& a = s.placed[i];
    if (a.left < 0 || a.top < 0 || a.right > w || a.bottom > h) {
      faults.push_back("clipped: " + where(a));
    }
    for (std::size_t j = i + 1; j < s.placed.size(); ++j) {
      const SvgText& b = s.placed[j];
      // A boxed label is drawn twice in the same place (its box, its text).
      if (a.text == b.text && a.x == b.x && a.y == b.y) continue;
      const double dx = std::min(a.right, b.right) - std::max(a.left, b.left);
      const double dy = std::min(a.bottom, b.bottom) - std::max(a.top, b.top);
      if (dx > slack_px && dy > slack_px)
        faults.push_back("overlap: " + where(a) + " and " + where(b));
    }
  }
  return faults;
}

inline SvgSummary check_svg(const std::string& text) {
  SvgSummary out;
  detail::SvgState state;
  state.out = &out;
  XML_Parser parser = XML_ParserCreate("UTF-8");
  XML_SetUserData(parser, &state);
  XML_SetElementHandler(parser, detail::svg_start, detail::svg_end);
  XML_SetCharacterDataHandler(parser, detail::svg_chars);
  if (XML_Parse(parser, text.data(), static_cast<int>(text.size()), 1) == XML_STATUS_ERROR) {
    out.error = std::string(XML_ErrorString(XML_GetErrorCode(parser))) + " at line " +
                std::to_string(XML_GetCurrentLineNumber(parser));
  } else {
    out.well_formed = true;
  }
  XML_ParserFree(parser);
  return out;
}

}  // namespace boram::testing
