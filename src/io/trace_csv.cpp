#include "io/trace_csv.hpp"

#include <fmt/format.h>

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

}  // namespace boram
