// The closed-loop trace file of `boram simulate -o` and `boram-simrig
// --apparatus balance --trace` (docs/formats.md).
#pragma once

#include <string>
#include <vector>

#include "core/closed_loop.hpp"

namespace boram {

// The first line of that file, without its newline.
std::string closed_loop_trace_header(bool with_reference);

// t_s,x_m,theta_rad,x_dot_m_s,theta_dot_rad_s,v_left_V,v_right_V, then
// x_ref_m,x_est_m when `with_reference`.
std::string closed_loop_trace_csv(const std::vector<TraceRow>& rows, bool with_reference);

}  // namespace boram
