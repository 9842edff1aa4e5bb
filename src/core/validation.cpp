#include "core/validation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"

namespace boram {

std::vector<double> centred_speed(const std::vector<double>& t, const std::vector<double>& a,
                                  int half_window) {
  if (t.size() != a.size()) throw Error("centred_speed: time and angle differ in length");
  if (half_window < 1) throw Error("centred_speed: the half window must be at least one row");
  const std::size_t n = t.size(), h = static_cast<std::size_t>(half_window);
  std::vector<double> w(n, std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = h; i + h < n; ++i) w[i] = (a[i + h] - a[i - h]) / (t[i + h] - t[i - h]);
  return w;
}

SpeedComparison compare_speeds(const std::vector<double>& w, const std::vector<double>& w_hat,
                               int max_lag) {
  if (w.size() != w_hat.size()) throw Error("compare_speeds: the two speeds differ in length");
  std::vector<double> e, m;
  for (std::size_t i = 0; i < w.size(); ++i) {
    if (std::isfinite(w[i]) && std::isfinite(w_hat[i])) {
      e.push_back(w[i] - w_hat[i]);
      m.push_back(w[i]);
    }
  }
  SpeedComparison c;
  c.samples = e.size();
  if (e.size() < 3) throw Error("too few rows to compare the measured and predicted speeds");
  double mean = 0;
  for (double v : m) mean += v;
  mean /= static_cast<double>(m.size());
  for (std::size_t i = 0; i < e.size(); ++i) {
    c.sum_sq_residual += e[i] * e[i];
    c.sum_sq_deviation += (m[i] - mean) * (m[i] - mean);
  }
  c.fit_percent = c.sum_sq_deviation > 0
                      ? 100 * (1 - std::sqrt(c.sum_sq_residual / c.sum_sq_deviation))
                      : -std::numeric_limits<double>::infinity();
  c.rmse_rad_s = std::sqrt(c.sum_sq_residual / static_cast<double>(e.size()));
  // Whiteness: r_k = sum (e_i - ebar)(e_{i+k} - ebar) / sum (e_i - ebar)^2.
  double ebar = 0;
  for (double v : e) ebar += v;
  ebar /= static_cast<double>(e.size());
  double r0 = 0;
  for (double v : e) r0 += (v - ebar) * (v - ebar);
  const std::size_t lags = std::min<std::size_t>(static_cast<std::size_t>(max_lag), e.size() - 1);
  for (std::size_t k = 1; k <= lags && r0 > 0; ++k) {
    double rk = 0;
    for (std::size_t i = 0; i + k < e.size(); ++i) rk += (e[i] - ebar) * (e[i + k] - ebar);
    c.autocorrelation_max = std::max(c.autocorrelation_max, std::abs(rk / r0));
  }
  c.bound_99 = 2.5758293035489 / std::sqrt(static_cast<double>(e.size()));
  c.white = c.autocorrelation_max <= c.bound_99;
  return c;
}

QuantisationFloor quantisation_floor(const std::vector<double>& t_s,
                                     const std::vector<double>& predicted, double q,
                                     int half_window, int phases) {
  if (!(q > 0)) throw Error("quantisation_floor: the encoder resolution must be positive");
  if (phases < 2) throw Error("quantisation_floor: at least two phases");
  const std::vector<double> exact = centred_speed(t_s, predicted, half_window);
  std::vector<double> rmse;
  QuantisationFloor f;
  for (int b = 0; b < phases; ++b) {
    const double phase = (b + 0.5) / phases;
    std::vector<double> counted(predicted.size());
    const double first = std::floor(phase + predicted.front() / q);
    for (std::size_t i = 0; i < predicted.size(); ++i) {
      counted[i] = q * (std::floor(phase + predicted[i] / q) - first);
    }
    const SpeedComparison c = compare_speeds(centred_speed(t_s, counted, half_window), exact);
    rmse.push_back(c.rmse_rad_s);
    f.samples = c.samples;
  }
  double mean = 0;
  for (double r : rmse) mean += r;
  mean /= static_cast<double>(rmse.size());
  double ss = 0;
  for (double r : rmse) ss += (r - mean) * (r - mean);
  f.rmse_rad_s = mean;
  f.rmse_spread_rad_s = std::sqrt(ss / static_cast<double>(rmse.size() - 1));
  return f;
}

SpeedComparison pool(const std::vector<SpeedComparison>& parts) {
  SpeedComparison c;
  for (const SpeedComparison& p : parts) {
    c.sum_sq_residual += p.sum_sq_residual;
    c.sum_sq_deviation += p.sum_sq_deviation;
    c.samples += p.samples;
    c.autocorrelation_max = std::max(c.autocorrelation_max, p.autocorrelation_max);
  }
  if (c.samples == 0) return c;
  c.fit_percent = c.sum_sq_deviation > 0
                      ? 100 * (1 - std::sqrt(c.sum_sq_residual / c.sum_sq_deviation))
                      : -std::numeric_limits<double>::infinity();
  c.rmse_rad_s = std::sqrt(c.sum_sq_residual / static_cast<double>(c.samples));
  c.bound_99 = 2.5758293035489 / std::sqrt(static_cast<double>(c.samples));
  c.white = c.autocorrelation_max <= c.bound_99;
  return c;
}

}  // namespace boram
