// The --plot FILE flag every command with a figure shares: SVG by default,
// PNG or PDF by the file's extension, checked when the flags are parsed (an
// unknown extension is a usage error, exit 2, before any work is done).
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "cli/command.hpp"
#include "cli/paths.hpp"
#include "core/error.hpp"
#include "present/plot.hpp"

namespace boram::cli {

inline CLI::Option* add_plot_option(CLI::App* sub, std::string& path, const std::string& what) {
  CLI::Validator figure_path(
      [](std::string& p) {
        try {
          plot::format_for_path(p);
          return std::string();
        } catch (const Error& e) {
          return std::string(e.what());
        }
      },
      "FILE.svg|.png|.pdf");
  return writes_file(
      sub->add_option("--plot", path,
                      "Draw " + what +
                          " into this file: SVG, or PNG/PDF by the extension .png/.pdf "
                          "(needs gnuplot, Debian package gnuplot-nox)")
          ->check(figure_path),
      output_kinds::figure());
}

// Draws `figure` into `path` (plot::write_figure) and says so on stderr, as
// every written file is announced (announce_written).
inline void write_plot(const plot::Figure& figure, const std::string& path) {
  plot::write_figure(figure, path);
  announce_written(path);
}

}  // namespace boram::cli
