#include "core/back_emf.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "core/constants.hpp"
#include "core/error.hpp"

namespace boram {
namespace {
constexpr std::size_t kMinRows = 20;
}  // namespace

double adc_count_to_V(double adc, double adc_reference_V) {
  return (adc + 0.5) * adc_reference_V / 1024;
}

double divider_a5_V(double emf_V, double bias_V, double r1_ohm, double r2_ohm, double motor_ohm) {
  // One loop: e -> R -> R1 -> A5 -> R2 -> V_bias, current i = (e - V_bias) /
  // (R + R1 + R2); V_A5 = V_bias + R2 i.
  const double total = motor_ohm + r1_ohm + r2_ohm;
  return bias_V * (motor_ohm + r1_ohm) / total + emf_V * r2_ohm / total;
}

// The model. A5 sees the divider's Thevenin voltage V0 + g e (V0 = V_bias
// R1/(R1+R2), g = R2/(R1+R2)) through R1 || R2 and the capacitor C, a
// first-order low-pass of time constant tau (plus the ADC's sampling delay,
// which to first order adds to tau):
//   tau du/dt + u = V0 + g K w_enc(t).
// Integrating from the first row's time t_0 to row i's t_i, with theta the
// wheel's encoder angle (d theta/dt = w_enc):
//   int_{t_0}^{t_i} u dt = g K (theta_i - theta_0) + V0 (t_i - t_0) - tau u_i + tau u_0.
// Measured: u_i = (adc_i + 0.5) Vref / 1024, the integral Y_i by the
// trapezoid rule, theta_i = 2 pi counts_i / cpr. So, with c = tau u_0,
//   Y_i = a (theta_i - theta_0) + V0 (t_i - t_0) - tau u_i + c,   a = g K,
// linear in (a, V0, tau, c): ordinary least squares over the rows, no
// derivative of the encoder angle anywhere. K = |a| / g.
//
// Uncertainty. Two noises reach Y, and neither is white in the way ordinary
// least squares assumes:
//  - the encoder's quantisation (theta_i off by up to half a count): in the
//    regressor, but of the size of the residuals, nearly white while the
//    wheel turns fast and constant while it creeps. Its part of the
//    covariance is s^2 (X'X)^-1, s^2 the residuals' variance, multiplied by
//    the AR(1) factor (1 + rho) / (1 - rho) (rho the residuals' lag-1
//    autocorrelation, the factor at least 1);
//  - A5's noise and quantisation, sigma_u per sample, summed into Y: a random
//    walk, Cov(Y_i, Y_j) = q min(i, j), q = sigma_u^2 dt^2. It hides in the
//    residuals (at 500 Hz its increments are ~1e-5 of the encoder part) yet
//    dominates K's error, so it is not estimated from them: sigma_u^2 comes
//    from A5's own second differences over the rows while the wheel turns,
//    var(u_{i+1} - 2 u_i + u_{i-1}) / 6 (the signal's second difference is
//    negligible at the sampling rate). Its covariance is the sandwich
//      (X'X)^-1 [q sum_{k>=1} S_k S_k'] (X'X)^-1,   S_k = sum_{i>=k} x_i,
//    the exact form of X' Cov X for min(i, j) = sum_{k>=1} [k <= i][k <= j].
// The divider gain's own relative uncertainty adds in quadrature:
//   (sd K / K)^2 = var(a) / a^2 + (sd g / g)^2.
BackEmfFit fit_back_emf(const BackEmfData& d) {
  const std::size_t n = d.t_s.size();
  if (d.counts.size() != n || d.adc.size() != n) {
    throw Error(fmt::format("back-emf fit: {} times, {} encoder counts and {} A5 counts", n,
                            d.counts.size(), d.adc.size()));
  }
  if (!(d.divider_gain > 0 && d.divider_gain < 1)) {
    throw Error(fmt::format("divider gain {} must be in (0, 1): R2 / (R1 + R2)", d.divider_gain));
  }
  if (!(d.divider_gain_stddev >= 0) || !std::isfinite(d.divider_gain_stddev)) {
    throw Error(
        fmt::format("divider gain standard deviation {} must be >= 0", d.divider_gain_stddev));
  }
  if (d.encoder_cpr <= 0) throw Error("encoder_cpr must be positive");
  if (!(d.adc_reference_V > 0)) throw Error("adc_reference_V must be positive");
  if (n < kMinRows) throw Error(fmt::format("{} rows: the fit needs at least {}", n, kMinRows));

  // The rows while the wheel turns, and half a second of rest either side
  // (they pin V0).
  std::size_t first_move = n, last_move = 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (d.counts[i] != d.counts[i - 1]) {
      if (first_move == n) first_move = i - 1;
      last_move = i;
    }
  }
  if (first_move == n) throw Error("the wheel never moved (its encoder count never changed)");
  const double margin_s = 0.5;
  std::size_t lo = first_move, hi = last_move;
  while (lo > 0 && d.t_s[first_move] - d.t_s[lo - 1] <= margin_s) --lo;
  while (hi + 1 < n && d.t_s[hi + 1] - d.t_s[last_move] <= margin_s) ++hi;
  const std::size_t m = hi - lo + 1;
  if (m < kMinRows) {
    throw Error(
        fmt::format("the wheel turned over {} rows only: the fit needs at least {}", m, kMinRows));
  }
  for (std::size_t i = lo; i <= hi; ++i) {
    if (!(d.adc[i] > 0 && d.adc[i] < 1023)) {
      throw Error(
          fmt::format("A5 reads {} at t = {} s: the emf is outside the divider's range (a smaller "
                      "divider gain, or a lower drop)",
                      d.adc[i], d.t_s[i]));
    }
  }

  // Columns: theta - theta_0, t - t_0, u, 1; each scaled to unit RMS for the
  // conditioning of the normal equations.
  Eigen::MatrixXd X(static_cast<Eigen::Index>(m), 4);
  Eigen::VectorXd Y(static_cast<Eigen::Index>(m));
  const double rad_per_count = kTwoPi / d.encoder_cpr;
  double integral = 0;
  double u_prev = adc_count_to_V(d.adc[lo], d.adc_reference_V);
  for (std::size_t i = lo; i <= hi; ++i) {
    const double u = adc_count_to_V(d.adc[i], d.adc_reference_V);
    if (i > lo) integral += 0.5 * (u + u_prev) * (d.t_s[i] - d.t_s[i - 1]);
    u_prev = u;
    const auto r = static_cast<Eigen::Index>(i - lo);
    X(r, 0) = static_cast<double>(d.counts[i] - d.counts[lo]) * rad_per_count;
    X(r, 1) = d.t_s[i] - d.t_s[lo];
    X(r, 2) = -u;
    X(r, 3) = 1;
    Y(r) = integral;
  }
  Eigen::Vector4d scale;
  for (int c = 0; c < 4; ++c) {
    scale(c) = std::sqrt(X.col(c).squaredNorm() / static_cast<double>(m));
    if (!(scale(c) > 0)) scale(c) = 1;
  }
  const Eigen::MatrixXd Xs = X * scale.cwiseInverse().asDiagonal();
  const Eigen::Matrix4d normal = Xs.transpose() * Xs;
  const Eigen::LDLT<Eigen::Matrix4d> ldlt(normal);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-14)) {
    throw Error("the back-emf equations are singular (does the wheel's speed vary?)",
                ErrorKind::kFitFailed);
  }
  const Eigen::Vector4d beta_s = ldlt.solve(Xs.transpose() * Y);
  const Eigen::Vector4d beta = beta_s.cwiseQuotient(scale);
  const Eigen::VectorXd resid = Y - X * beta;
  const double ss = resid.squaredNorm();
  double lag = 0;
  for (Eigen::Index i = 1; i < resid.size(); ++i) lag += resid(i) * resid(i - 1);
  const double rho = ss > 0 ? lag / ss : 0;
  const double inflation = rho > 0 ? (1 + rho) / std::max(1 - rho, 1e-6) : 1;
  const double s2 = ss / static_cast<double>(m - 4);
  // A5's per-sample noise from its second differences while the wheel turns.
  double d2_sum = 0;
  std::size_t d2_n = 0;
  for (std::size_t i = std::max<std::size_t>(first_move, 1); i + 1 <= last_move; ++i) {
    const double d2 = d.adc[i + 1] - 2 * d.adc[i] + d.adc[i - 1];
    d2_sum += d2 * d2;
    ++d2_n;
  }
  const double lsb_V = d.adc_reference_V / 1024;
  const double sigma_u2 =
      std::max(d2_n > 0 ? d2_sum / static_cast<double>(d2_n) / 6 : 0.0, 1.0 / 12) * lsb_V * lsb_V;
  const double dt = (d.t_s[hi] - d.t_s[lo]) / static_cast<double>(m - 1);
  const double q = sigma_u2 * dt * dt;
  Eigen::Matrix4d walk = Eigen::Matrix4d::Zero();
  Eigen::Vector4d suffix = Eigen::Vector4d::Zero();
  for (Eigen::Index k = static_cast<Eigen::Index>(m) - 1; k >= 1; --k) {
    suffix += Xs.row(k).transpose();
    walk += suffix * suffix.transpose();
  }
  const Eigen::Matrix4d inv = ldlt.solve(Eigen::Matrix4d::Identity());
  const Eigen::Matrix4d cov_s = inv * (s2 * inflation) + inv * (q * walk) * inv;
  const double var_a = cov_s(0, 0) / (scale(0) * scale(0));

  BackEmfFit f;
  const double a = beta(0), g = d.divider_gain;
  f.reversed = a < 0;
  f.K_Nm_per_A = std::abs(a) / g;
  const double rel_fit = std::sqrt(var_a) / std::abs(a);
  const double rel_gain = d.divider_gain_stddev / g;
  f.K_Nm_per_A_stddev_fit = f.K_Nm_per_A * rel_fit;
  f.K_Nm_per_A_stddev = f.K_Nm_per_A * std::sqrt(rel_fit * rel_fit + rel_gain * rel_gain);
  f.a5_zero_emf_V = beta(1);
  f.bias_source_V = beta(1) / (1 - g);
  f.filter_tau_s = beta(2);
  f.rmse_V_s = std::sqrt(ss / static_cast<double>(m)) / g;
  f.residual_lag1_correlation = rho;
  f.variance_inflation = inflation;
  f.a5_noise_V = std::sqrt(sigma_u2);
  f.samples = m;
  f.first_row = lo;
  f.last_row = hi;
  for (std::size_t i = lo; i <= hi; ++i) {
    const double e = (adc_count_to_V(d.adc[i], d.adc_reference_V) - f.a5_zero_emf_V) / g;
    f.peak_emf_V = std::max(f.peak_emf_V, std::abs(e));
  }
  if (f.reversed) {
    f.warnings.push_back(
        "the emf is negative while the encoder counts up: the leads are the other way round "
        "(lead A on ground); K is the magnitude");
  }
  if (!(f.filter_tau_s > -1e-3 && f.filter_tau_s < 0.1)) {
    f.warnings.push_back(fmt::format(
        "the fitted low-pass time constant {:.3g} s is far from the divider's R1 || R2 C "
        "(8.3 ms for 910k, 91k, 100 nF): check the wiring",
        f.filter_tau_s));
  }
  const double revolutions =
      static_cast<double>(std::abs(d.counts[last_move] - d.counts[first_move])) / d.encoder_cpr;
  if (revolutions < 2) {
    f.warnings.push_back(fmt::format(
        "the wheel turned {:.2f} revolutions only: K rests on few encoder counts", revolutions));
  }
  return f;
}

}  // namespace boram
