// Checks a figure as a browser would read it: the SVG must parse as XML
// (expat), and the series it draws are counted from gnuplot's plot groups
// (<g id="gnuplot_plot_N<panel>"> titled with the series' names by
// present/plot.cpp), with the markers each one holds.
#pragma once

#include <expat.h>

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

struct SvgSummary {
  bool well_formed = false;
  std::string error;  // expat's message and line when not well formed
  std::string root;   // name of the root element
  std::string width, height;
  std::vector<SvgPlot> plots;
  std::vector<std::string> texts;  // every <text> content, in order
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
};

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
  }
  if (s->depth == s->plot_depth) s->plot_depth = -1;
  --s->depth;
}

inline void svg_chars(void* data, const XML_Char* text, int len) {
  auto* s = static_cast<SvgState*>(data);
  if (s->in_title || s->in_text) s->buffer.append(text, static_cast<std::size_t>(len));
}
}  // namespace detail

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
