// A model judged on a run it was not fitted on: the simulated wheel speed
// against the measured one (the NRMSE fit of MATLAB's `compare`) and the
// whiteness of the residual (the autocorrelation test of `resid`). Pure
// computation; docs/drive-model.md, "Validation".
#pragma once

#include <cstddef>
#include <vector>

namespace boram {

// The speed estimator applied alike to the measured and the predicted angle:
// the centred difference over +-half_window rows,
//   w_i = (theta_{i+h} - theta_{i-h}) / (t_{i+h} - t_{i-h}),
// defined for rows h .. n-1-h (NaN elsewhere). At 500 Hz and h = 5 it is the
// mean speed over 20 ms: one 128-count encoder edge at 1.6 rad/s.
std::vector<double> centred_speed(const std::vector<double>& t_s,
                                  const std::vector<double>& angle_rad, int half_window);

struct SpeedComparison {
  double fit_percent = 0;          // 100 (1 - |w - w_hat| / |w - mean(w)|)
  double rmse_rad_s = 0;           // of w - w_hat
  double autocorrelation_max = 0;  // max |r_k| of the residual over lags 1..max_lag
  double bound_99 = 0;             // 2.576 / sqrt(N): the 99 % bound of a white residual
  bool white = false;
  std::size_t samples = 0;
  // The pieces, for pooling several logs: sum of squared residuals and of
  // squared deviations of w from its mean.
  double sum_sq_residual = 0, sum_sq_deviation = 0;
};

// Compares measured and predicted speeds over the rows where both are finite.
SpeedComparison compare_speeds(const std::vector<double>& measured_rad_s,
                               const std::vector<double>& predicted_rad_s, int max_lag = 25);

// The residual a right model would leave: the prediction itself, quantised
// by the encoder (q = resolution_rad) with its edges at `phases` phases
// spread over a count, through the same speed estimator, against the
// unquantised prediction. A model whose residual is near this floor
// explains the run down to the encoder; one well above it leaves something
// the encoder did see. (A whiteness test has no such floor: at 128 counts
// the quantisation's own residual is far from white.)
struct QuantisationFloor {
  double rmse_rad_s = 0;         // the mean over the phases
  double rmse_spread_rad_s = 0;  // their standard deviation
  std::size_t samples = 0;
};
QuantisationFloor quantisation_floor(const std::vector<double>& t_s,
                                     const std::vector<double>& predicted_angle_rad,
                                     double resolution_rad, int half_window, int phases = 8);

// The pooled fit of several comparisons (each log's residual and deviation
// from its own mean, summed); autocorrelation: the largest of the logs'.
SpeedComparison pool(const std::vector<SpeedComparison>& parts);

}  // namespace boram
