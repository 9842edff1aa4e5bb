// The fitted models of the identification commands evaluated where a figure
// needs them (rates as well as angles), and rates measured from sampled
// angles. Pure computation; the figures (present/figures.hpp) only place these on
// axes.
#pragma once

#include <vector>

#include "core/drop_weight.hpp"
#include "core/torque_speed.hpp"

namespace boram {

// d theta / dt of the drop-weight model of core/drop_weight.hpp
// (p = [c, t0, td, a1, a2]): 0 at rest, a1 (t - t0) accelerating,
// w_d + a2 (t - td) coasting (w_d = a1 (td - t0)), 0 once stopped.
double drop_weight_rate(double t_s, const DropWeightParams& p);

// The encoder angle in the fit's frame: direction * (counts - counts[0]) * q,
// as fit_drop_weight measures it (so that drop_weight_angle(t, fit.params)
// is its model).
std::vector<double> drop_weight_measured_angle(const EncoderTrace& trace, const DropWeightFit& fit);

// The spin-up of a fitted torque-speed step (core/torque_speed.hpp):
// w(t) = w_inf (1 - e^(-(t - t0)/T)) for t >= t0 = start_s + start_offset_s,
// 0 before.
double spin_up_speed(const TorqueSpeedCurve& curve, double t_s);

// The torque-speed line of a curve (eq. 26): tau = intercept + slope * w.
double torque_speed_line(const TorqueSpeedCurve& curve, double speed_rad_s);

// Rates from sampled angles: the central difference over the samples within
// +-window_s/2 of each sample (one-sided at the ends), so that an encoder's
// quantisation is averaged over the window. Exact for quadratics sampled
// uniformly.
std::vector<double> difference_rate(const std::vector<double>& t_s,
                                    const std::vector<double>& angle_rad, double window_s);

// Rates from an encoder's counts timed at their changes, as a slow encoder
// is read: from each row where the angle changed to the first later row where
// it has changed again, at least `min_counts` quanta and `min_interval_s` on,
// the angle moved over the time taken, placed at the middle of that time. Its
// error is a sample period over the interval, not a count over a fixed
// window, so a slow wheel's rate does not fall into bands one count apart.
struct TimedRates {
  std::vector<double> t_s, rate_rad_s;
};
TimedRates count_timed_rate(const std::vector<double>& t_s, const std::vector<double>& angle_rad,
                            double quantum_rad, int min_counts, double min_interval_s = 0);

}  // namespace boram
