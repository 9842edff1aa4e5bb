// A figure's file format, told by its path's extension: what `boram plot`
// outputs write (present/plot.hpp) and what the output check recognises an
// existing figure by (formats/output_guard.hpp).
#pragma once

#include <string>

namespace boram::plot {

enum class Format { kSvg, kPng, kPdf };

// The format for an output path: ".png" PNG, ".pdf" PDF, ".svg" or no
// extension SVG. Throws boram::Error naming the path for any other extension.
Format format_for_path(const std::string& path);

}  // namespace boram::plot
