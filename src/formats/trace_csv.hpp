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

// That file read back, either form (x_ref_m and x_est_m are NaN without the
// reference columns). Throws boram::Error naming the file, and the line and
// column, for a header that is not one of the two or a row that is not
// finite numbers in order of time.
std::vector<TraceRow> read_closed_loop_trace(const std::string& path);

}  // namespace boram
