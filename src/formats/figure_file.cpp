#include "formats/figure_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>

#include "core/error.hpp"

namespace boram::plot {

Format format_for_path(const std::string& path) {
  std::string name = path.substr(path.find_last_of('/') + 1);
  auto dot = name.find_last_of('.');
  if (dot == std::string::npos || dot == 0) return Format::kSvg;
  std::string ext = name.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == "svg") return Format::kSvg;
  if (ext == "png") return Format::kPng;
  if (ext == "pdf") return Format::kPdf;
  throw Error(fmt::format("{}: unknown figure format '.{}' (use .svg, .png or .pdf)", path, ext));
}

}  // namespace boram::plot
