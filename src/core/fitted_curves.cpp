#include "core/fitted_curves.hpp"

#include <algorithm>
#include <cmath>

namespace boram {

double drop_weight_rate(double t_s, const DropWeightParams& p) {
  const double t0 = p(1), td = p(2), a1 = p(3), a2 = p(4);
  if (t_s < t0) return 0;
  if (t_s < td) return a1 * (t_s - t0);
  const double w_d = a1 * (td - t0);
  const double w = w_d + a2 * (t_s - td);
  // Stopped once the coasting rate reaches zero (ts = td - w_d / a2).
  return (a2 < 0 && w < 0) || (a2 > 0 && w > 0) ? 0 : w;
}

std::vector<double> drop_weight_measured_angle(const EncoderTrace& trace,
                                               const DropWeightFit& fit) {
  std::vector<double> theta(trace.counts.size());
  if (trace.counts.empty()) return theta;
  const std::int64_t c0 = trace.counts.front();
  for (std::size_t i = 0; i < theta.size(); ++i) {
    theta[i] = static_cast<double>(fit.direction * (trace.counts[i] - c0)) * fit.quantum_rad;
  }
  return theta;
}

double spin_up_speed(const TorqueSpeedCurve& c, double t_s) {
  const double t0 = c.start_s + c.start_offset_s;
  if (t_s < t0 || !(c.time_constant_s > 0)) return 0;
  return c.final_speed_rad_s * (1 - std::exp(-(t_s - t0) / c.time_constant_s));
}

double torque_speed_line(const TorqueSpeedCurve& c, double speed_rad_s) {
  return c.intercept_Nm + c.slope_Nm_s_per_rad * speed_rad_s;
}

std::vector<double> difference_rate(const std::vector<double>& t, const std::vector<double>& a,
                                    double window_s) {
  const std::size_t n = std::min(t.size(), a.size());
  std::vector<double> rate(n, std::nan(""));
  if (n < 2) return rate;
  const double half = std::max(window_s, 0.0) / 2;
  std::size_t lo = 0, hi = 0;
  for (std::size_t i = 0; i < n; ++i) {
    while (lo < i && t[lo] < t[i] - half) ++lo;
    if (hi < i) hi = i;
    while (hi + 1 < n && t[hi + 1] <= t[i] + half) ++hi;
    // At least one neighbour on each side where there is one, so that the
    // difference is central away from the ends.
    std::size_t l = lo == i && i > 0 ? i - 1 : lo;
    std::size_t h = hi == i && i + 1 < n ? i + 1 : hi;
    // Symmetric about i where both sides exist (exact for quadratics).
    if (l < i && h > i) {
      std::size_t k = std::min(i - l, h - i);
      l = i - k;
      h = i + k;
    }
    rate[i] = (a[h] - a[l]) / (t[h] - t[l]);
  }
  return rate;
}

TimedRates count_timed_rate(const std::vector<double>& t, const std::vector<double>& a,
                            double quantum_rad, int min_counts, double min_interval_s) {
  TimedRates out;
  const std::size_t n = std::min(t.size(), a.size());
  const double span = std::abs(quantum_rad) * std::max(min_counts, 1) * (1 - 1e-9);
  std::vector<std::size_t> changes;  // rows where the angle differs from the row before
  for (std::size_t i = 1; i < n; ++i) {
    if (a[i] != a[i - 1]) changes.push_back(i);
  }
  std::size_t j = 0;
  for (std::size_t k = 0; k < changes.size(); ++k) {
    const std::size_t from = changes[k];
    j = std::max(j, k + 1);
    while (j < changes.size() &&
           (std::abs(a[changes[j]] - a[from]) < span || t[changes[j]] - t[from] < min_interval_s)) {
      ++j;
    }
    if (j >= changes.size()) break;
    const std::size_t to = changes[j];
    out.t_s.push_back((t[from] + t[to]) / 2);
    out.rate_rad_s.push_back((a[to] - a[from]) / (t[to] - t[from]));
  }
  return out;
}

}  // namespace boram
