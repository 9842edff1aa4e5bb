#include "formats/trace_csv.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <sstream>

#include "core/error.hpp"
#include "formats/atomic_file.hpp"

namespace boram {

std::string closed_loop_trace_header(bool with_reference) {
  std::string out = "t_s,x_m,theta_rad,x_dot_m_s,theta_dot_rad_s,v_left_V,v_right_V";
  if (with_reference) out += ",x_ref_m,x_est_m";
  return out;
}

std::string closed_loop_trace_csv(const std::vector<TraceRow>& rows, bool with_reference) {
  std::string out = closed_loop_trace_header(with_reference) + "\n";
  for (const TraceRow& r : rows) {
    out += fmt::format("{:.6f},{:.9g},{:.9g},{:.9g},{:.9g},{:.6g},{:.6g}", r.t_s, r.x_m,
                       r.theta_rad, r.x_dot_m_s, r.theta_dot_rad_s, r.v_left_V, r.v_right_V);
    out += with_reference ? fmt::format(",{:.6g},{:.9g}\n", r.x_ref_m, r.x_est_m) : "\n";
  }
  return out;
}

std::vector<TraceRow> read_closed_loop_trace(const std::string& path) {
  std::istringstream in(read_file(path));
  std::string line;
  if (!std::getline(in, line)) throw Error(fmt::format("{}: empty: not a closed-loop trace", path));
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const bool with_reference = line == closed_loop_trace_header(true);
  if (!with_reference && line != closed_loop_trace_header(false)) {
    throw Error(
        fmt::format("{}:1: not a closed-loop trace (expected the header '{}', as `boram "
                    "simulate -o` and `boram-simrig --trace` write)",
                    path, closed_loop_trace_header(false)));
  }
  const std::size_t columns = with_reference ? 9 : 7;
  std::vector<TraceRow> rows;
  for (int number = 2; std::getline(in, line); ++number) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::vector<std::string> cells;
    for (std::size_t start = 0;;) {
      const std::size_t comma = line.find(',', start);
      cells.push_back(line.substr(start, comma == std::string::npos ? comma : comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    if (cells.size() != columns) {
      throw Error(
          fmt::format("{}:{}: {} columns, expected {}", path, number, cells.size(), columns));
    }
    double v[9];
    v[7] = v[8] = std::numeric_limits<double>::quiet_NaN();
    for (std::size_t c = 0; c < columns; ++c) {
      std::size_t used = 0;
      double x = 0;
      try {
        x = std::stod(cells[c], &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != cells[c].size() || !std::isfinite(x)) {
        throw Error(fmt::format("{}:{}: column {} = '{}' is not a finite number", path, number,
                                c + 1, cells[c]));
      }
      v[c] = x;
    }
    if (!rows.empty() && !(v[0] > rows.back().t_s)) {
      throw Error(
          fmt::format("{}:{}: t_s = {} does not follow {}", path, number, v[0], rows.back().t_s));
    }
    rows.push_back({v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8]});
  }
  if (rows.empty()) throw Error(fmt::format("{}: a closed-loop trace without rows", path));
  return rows;
}

}  // namespace boram
