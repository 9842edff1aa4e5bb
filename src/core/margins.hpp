// Stability margins of a discrete state-feedback loop broken at the plant
// input. The plant x[k+1] = Ad x[k] + Bd u[k] with u = -K x has, cut at u, the
// loop transfer L(z) = K (z I - Ad)^-1 Bd; the closed loop is 1 + L(z) = 0
// (Franklin, Powell and Workman, "Digital Control of Dynamic Systems",
// section 7.4, the discrete Nyquist criterion). Single input.
#pragma once

#include <Eigen/Dense>
#include <complex>
#include <vector>

namespace boram {

// L(e^(j omega Ts)) at `omega_rad_s`.
std::complex<double> loop_response(const Eigen::MatrixXd& Ad, const Eigen::VectorXd& Bd,
                                   const Eigen::RowVectorXd& K, double ts_s, double omega_rad_s);

struct LoopMargins {
  // The factors k on the loop (u = -k K x) nearest 1 at which a closed-loop
  // pole reaches the unit circle: the loop is stable for k in (lower, upper).
  // `gain_margin_lower` is 0 when no k in (0, 1) reaches it (an open-loop
  // stable plant); `gain_margin_upper` is infinite when no k > 1 does.
  double gain_margin_lower = 0;
  double gain_margin_upper = 0;
  double gain_margin_lower_at_rad_s = 0;  // the phase crossover of each
  double gain_margin_upper_at_rad_s = 0;
  // At each gain crossover (|L| = 1) the phase margin is 180 deg + arg L,
  // wrapped to (-180, 180]; the loop's is the smallest. Infinite when |L|
  // never crosses 1.
  double phase_margin_deg = 0;
  double phase_margin_at_rad_s = 0;
  // The smallest pure delay that destabilises the loop: min over the gain
  // crossovers of the phase margin (wrapped to [0, 360) deg) over the
  // crossover frequency. Infinite when |L| never crosses 1.
  double delay_margin_s = 0;
  double delay_margin_at_rad_s = 0;
  std::vector<double> gain_crossovers_rad_s;   // |L| = 1
  std::vector<double> phase_crossovers_rad_s;  // L real and negative
};

// Margins of the loop on (0, pi / Ts]. The crossings are bracketed on a
// logarithmic grid of `grid_points` frequencies from 1e-6 of the Nyquist
// frequency, and refined by bisection to 1e-12 relative. Throws boram::Error
// for sizes that do not match, a non-positive period, or a closed loop that is
// not stable (margins are those of a stable loop).
LoopMargins loop_margins(const Eigen::MatrixXd& Ad, const Eigen::VectorXd& Bd,
                         const Eigen::RowVectorXd& K, double ts_s, int grid_points = 20000);

struct FrequencyPoint {
  double omega_rad_s = 0;
  double magnitude = 0;  // |L|
  double phase_deg = 0;  // arg L, unwrapped along the frequencies
};

// |L| and arg L at `points` logarithmically spaced frequencies from
// `omega_min_rad_s` to the Nyquist frequency pi / Ts, for the figure.
std::vector<FrequencyPoint> loop_frequency_response(const Eigen::MatrixXd& Ad,
                                                    const Eigen::VectorXd& Bd,
                                                    const Eigen::RowVectorXd& K, double ts_s,
                                                    double omega_min_rad_s, int points);

}  // namespace boram
