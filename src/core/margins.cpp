#include "core/margins.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/constants.hpp"
#include "core/error.hpp"

namespace boram {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// L(e^(j theta)) at the normalised frequency theta = omega Ts.
std::complex<double> response_at(const Eigen::MatrixXd& Ad, const Eigen::VectorXd& Bd,
                                 const Eigen::RowVectorXd& K, double theta) {
  const Eigen::Index n = Ad.rows();
  const std::complex<double> z = std::polar(1.0, theta);
  const Eigen::MatrixXcd M = z * Eigen::MatrixXcd::Identity(n, n) - Ad.cast<std::complex<double>>();
  const Eigen::VectorXcd y = M.partialPivLu().solve(Bd.cast<std::complex<double>>());
  return (K.cast<std::complex<double>>() * y)(0);
}

// Bisection of the sign change of f on [a, b] (f(a), f(b) of opposite signs)
// to 1e-12 relative in theta.
template <class F>
double bisect(F f, double a, double b) {
  double fa = f(a);
  for (int i = 0; i < 200 && (b - a) > 1e-12 * b; ++i) {
    const double m = 0.5 * (a + b);
    const double fm = f(m);
    if ((fm < 0) == (fa < 0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
  }
  return 0.5 * (a + b);
}

double spectral_radius(const Eigen::MatrixXd& M) { return M.eigenvalues().cwiseAbs().maxCoeff(); }

void check_sizes(const Eigen::MatrixXd& Ad, const Eigen::VectorXd& Bd, const Eigen::RowVectorXd& K,
                 double ts_s) {
  if (Ad.rows() == 0 || Ad.rows() != Ad.cols() || Bd.size() != Ad.rows() || K.size() != Ad.rows()) {
    throw Error(fmt::format("loop margins: sizes do not match (Ad {}x{}, Bd {}, K {})", Ad.rows(),
                            Ad.cols(), Bd.size(), K.size()));
  }
  if (!(ts_s > 0) || !std::isfinite(ts_s)) {
    throw Error(fmt::format("loop margins: the sample period must be positive, not {}", ts_s));
  }
}

}  // namespace

std::complex<double> loop_response(const Eigen::MatrixXd& Ad, const Eigen::VectorXd& Bd,
                                   const Eigen::RowVectorXd& K, double ts_s, double omega_rad_s) {
  check_sizes(Ad, Bd, K, ts_s);
  return response_at(Ad, Bd, K, omega_rad_s * ts_s);
}

LoopMargins loop_margins(const Eigen::MatrixXd& Ad, const Eigen::VectorXd& Bd,
                         const Eigen::RowVectorXd& K, double ts_s, int grid_points) {
  check_sizes(Ad, Bd, K, ts_s);
  const double radius = spectral_radius(Ad - Bd * K);
  if (!(radius < 1)) {
    throw Error(fmt::format(
        "loop margins: the closed loop is not stable (largest pole magnitude {:.6g})", radius));
  }
  grid_points = std::max(grid_points, 100);
  auto L = [&](double theta) { return response_at(Ad, Bd, K, theta); };
  // The grid, logarithmic in theta from 1e-6 pi to pi.
  std::vector<double> theta(static_cast<std::size_t>(grid_points));
  for (int i = 0; i < grid_points; ++i) {
    theta[static_cast<std::size_t>(i)] =
        kPi * std::pow(10.0, -6.0 + 6.0 * i / static_cast<double>(grid_points - 1));
  }
  theta.back() = kPi;

  LoopMargins m;
  // Phase crossovers: Im L changes sign, or L is real at an end of the range
  // (z = 1 when Ad has no pole there, and z = -1, where L is real exactly).
  std::vector<std::pair<double, double>> real_points;  // {theta, Re L}
  auto consider_real = [&](double th) {
    const std::complex<double> l = L(th);
    // A sign change through a pole on the unit circle is not a crossing.
    if (!std::isfinite(std::abs(l)) || std::abs(l) > 1e12) return;
    if (std::abs(l.imag()) > 1e-6 * std::abs(l)) return;
    if (l.real() < 0) real_points.emplace_back(th, l.real());
  };
  {
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(Ad.rows(), Ad.cols());
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(I - Ad);
    const double smin = svd.singularValues().minCoeff();
    if (smin > 1e-9 * std::max(1.0, svd.singularValues().maxCoeff())) consider_real(0.0);
  }
  consider_real(kPi);
  auto im = [&](double th) { return L(th).imag(); };
  auto log_mag = [&](double th) { return std::log(std::abs(L(th))); };
  double prev_im = im(theta[0]);
  double prev_mag = log_mag(theta[0]);
  for (std::size_t i = 1; i < theta.size(); ++i) {
    const double cur_im = im(theta[i]);
    const double cur_mag = log_mag(theta[i]);
    // The end point z = -1 was considered above; a sign change just before it
    // is a crossing only inside the range.
    if (std::isfinite(prev_im) && std::isfinite(cur_im) && (prev_im < 0) != (cur_im < 0) &&
        !(i + 1 == theta.size() && cur_im == 0)) {
      consider_real(bisect(im, theta[i - 1], theta[i]));
    }
    if (std::isfinite(prev_mag) && std::isfinite(cur_mag) && (prev_mag < 0) != (cur_mag < 0)) {
      const double th = bisect(log_mag, theta[i - 1], theta[i]);
      const std::complex<double> l = L(th);
      double pm_deg = 180.0 + std::arg(l) * 180.0 / kPi;  // in (0, 360]
      if (pm_deg > 180.0) pm_deg -= 360.0;                // (-180, 180]
      const double omega = th / ts_s;
      m.gain_crossovers_rad_s.push_back(omega);
      const double positive_deg = pm_deg < 0 ? pm_deg + 360.0 : pm_deg;
      const double delay_s = positive_deg * kPi / 180.0 / omega;
      if (m.gain_crossovers_rad_s.size() == 1 || std::abs(pm_deg) < std::abs(m.phase_margin_deg)) {
        m.phase_margin_deg = pm_deg;
        m.phase_margin_at_rad_s = omega;
      }
      if (m.gain_crossovers_rad_s.size() == 1 || delay_s < m.delay_margin_s) {
        m.delay_margin_s = delay_s;
        m.delay_margin_at_rad_s = omega;
      }
    }
    prev_im = cur_im;
    prev_mag = cur_mag;
  }
  if (m.gain_crossovers_rad_s.empty()) {
    m.phase_margin_deg = kInf;
    m.delay_margin_s = kInf;
  }
  // Gain margins: the closed loop with u = -k K x has a pole on the unit
  // circle where k L = -1, k = -1 / Re L at a real-axis crossing.
  m.gain_margin_lower = 0;
  m.gain_margin_upper = kInf;
  std::sort(real_points.begin(), real_points.end());
  for (const auto& [th, re] : real_points) {
    const double k = -1.0 / re;
    m.phase_crossovers_rad_s.push_back(th / ts_s);
    if (k < 1 && k > m.gain_margin_lower) {
      m.gain_margin_lower = k;
      m.gain_margin_lower_at_rad_s = th / ts_s;
    }
    if (k > 1 && k < m.gain_margin_upper) {
      m.gain_margin_upper = k;
      m.gain_margin_upper_at_rad_s = th / ts_s;
    }
  }
  return m;
}

std::vector<FrequencyPoint> loop_frequency_response(const Eigen::MatrixXd& Ad,
                                                    const Eigen::VectorXd& Bd,
                                                    const Eigen::RowVectorXd& K, double ts_s,
                                                    double omega_min_rad_s, int points) {
  check_sizes(Ad, Bd, K, ts_s);
  const double omega_max = kPi / ts_s;
  if (!(omega_min_rad_s > 0) || !(omega_min_rad_s < omega_max) || points < 2) {
    throw Error(fmt::format("loop frequency response: need 0 < {} < {} rad/s and 2 points or more",
                            omega_min_rad_s, omega_max));
  }
  std::vector<FrequencyPoint> out;
  out.reserve(static_cast<std::size_t>(points));
  double previous_deg = 0;
  for (int i = 0; i < points; ++i) {
    const double omega = omega_min_rad_s *
                         std::pow(omega_max / omega_min_rad_s, i / static_cast<double>(points - 1));
    const std::complex<double> l = response_at(Ad, Bd, K, omega * ts_s);
    double deg = std::arg(l) * 180.0 / kPi;
    if (i > 0) deg += 360.0 * std::round((previous_deg - deg) / 360.0);
    previous_deg = deg;
    out.push_back({omega, std::abs(l), deg});
  }
  return out;
}

}  // namespace boram
