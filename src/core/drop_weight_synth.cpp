#include "core/drop_weight_synth.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "core/constants.hpp"

namespace boram {

DropWeightMotion ideal_drop_weight_motion(const DropWeightTruth& w) {
  const double m = w.load_mass_kg, r = w.pulley_radius_m, g = w.gravity_m_s2;
  DropWeightMotion out{};
  // J a1 = tau_g - tau_f (eq. 23) with m g - tau_g / r = m r a1 (eq. 24).
  out.accel_rad_s2 = (m * g * r - w.friction_torque_Nm) / (w.inertia_kgm2 + m * r * r);
  out.tau_g_Nm = m * r * (g - r * out.accel_rad_s2);
  out.decel_rad_s2 = -w.friction_torque_Nm / w.inertia_kgm2;  // J a2 = -tau_f (eq. 25)
  const double detach_angle_rad = w.drop_m / r;
  const double accel_time_s = std::sqrt(2 * detach_angle_rad / out.accel_rad_s2);
  out.detach_time_s = w.release_time_s + accel_time_s;
  out.detach_rate_rad_s = out.accel_rad_s2 * accel_time_s;
  out.stop_time_s = out.detach_time_s - out.detach_rate_rad_s / out.decel_rad_s2;
  out.duration_s = out.stop_time_s + w.rest_after_stop_s;
  return out;
}

double ideal_drop_weight_angle(const DropWeightMotion& m, double release_time_s, double t) {
  if (t <= release_time_s) return 0;
  if (t <= m.detach_time_s) {
    const double u = t - release_time_s;
    return 0.5 * m.accel_rad_s2 * u * u;
  }
  const double d = m.detach_time_s - release_time_s;
  const double detach_angle = 0.5 * m.accel_rad_s2 * d * d;
  const double u = std::fmin(t, m.stop_time_s) - m.detach_time_s;
  return detach_angle + m.detach_rate_rad_s * u + 0.5 * m.decel_rad_s2 * u * u;
}

SyntheticEncoder ideal_drop_weight_encoder(const DropWeightTruth& w) {
  assert(w.sample_rate_hz > 0 && w.encoder_cpr > 0 && (w.direction == 1 || w.direction == -1));
  const DropWeightMotion motion = ideal_drop_weight_motion(w);
  const double q = 2 * kPi / w.encoder_cpr;
  SyntheticEncoder out;
  const auto n = static_cast<std::size_t>(std::floor(motion.duration_s * w.sample_rate_hz)) + 1;
  out.t_s.reserve(n);
  out.counts.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / w.sample_rate_hz;
    const double angle = ideal_drop_weight_angle(motion, w.release_time_s, t);
    // Counts relative to the first reading: the counter starts at zero.
    const double x = w.encoder_phase + w.direction * angle / q;  // in counts
    double cell = std::floor(x);
    if (!w.edge_error_counts.empty()) {
      // Edge k sits at k + e(k): move the count when x is on the other side of it.
      const auto period = static_cast<long long>(w.edge_error_counts.size());
      auto error_of = [&](double k) {
        long long r = static_cast<long long>(k) % period;
        return w.edge_error_counts[static_cast<std::size_t>(r < 0 ? r + period : r)];
      };
      if (x < cell + error_of(cell)) {
        cell -= 1;
      } else if (x >= cell + 1 + error_of(cell + 1)) {
        cell += 1;
      }
    }
    cell -= std::floor(w.encoder_phase);
    out.t_s.push_back(t);
    out.counts.push_back(static_cast<std::int64_t>(cell));
  }
  return out;
}

SyntheticEncoder plant_drop_weight_encoder(const RobotParams& robot, const SimulationParams& sim,
                                           const Apparatus& apparatus, const DriveInput& drive,
                                           double release_s, double duration_s,
                                           double sample_rate_hz) {
  assert(sample_rate_hz > 0 && duration_s > 0 && apparatus.kind == ApparatusKind::kDropWeight);
  Plant plant(robot, sim, apparatus);
  const auto wheel = static_cast<std::size_t>(apparatus.wheel);
  const auto n = static_cast<std::size_t>(std::floor(duration_s * sample_rate_hz)) + 1;
  SyntheticEncoder out;
  out.t_s.reserve(n);
  out.counts.reserve(n);
  double now = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / sample_rate_hz;
    if (!plant.state().weight_released && t >= release_s) {
      if (release_s > now) plant.step(release_s - now, drive);
      now = std::max(now, release_s);
      plant.release_weight();
    }
    if (t > now) plant.step(t - now, drive);
    now = std::max(now, t);
    out.t_s.push_back(t);
    out.counts.push_back(plant.sense().encoder_counts[wheel]);
  }
  return out;
}

}  // namespace boram
