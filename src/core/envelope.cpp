#include "core/envelope.hpp"

#include <cmath>
#include <limits>

namespace boram {

Scenario envelope_scenario(EnvelopeKind kind, double size) {
  Scenario s;
  s.duration_s = kEnvelopeDuration_s;
  s.initial_theta_rad = 0;
  s.x_step_m = 0;
  s.x_step_time_s = kEnvelopeStart_s;
  s.impulse_rad_s = 0;
  s.impulse_width_s = kEnvelopePushWidth_s;
  // One pulse: the next would start after the end of the run.
  s.impulse_period_s = kEnvelopeDuration_s;
  s.impulse_start_s = kEnvelopeStart_s;
  s.theta_step_rad = 0;
  s.theta_step_time_s = kEnvelopeStart_s;
  s.theta_step_kind = ThetaStepKind::kTilt;
  switch (kind) {
    case EnvelopeKind::kTilt:
      s.theta_step_rad = size;
      break;
    case EnvelopeKind::kCgShift:
      s.theta_step_kind = ThetaStepKind::kCg;
      s.theta_step_rad = size;
      break;
    case EnvelopeKind::kPush:
      s.impulse_rad_s = size;
      break;
  }
  return s;
}

Envelope search_envelope(const std::function<bool(EnvelopeKind, double)>& run, double resolution) {
  Envelope e;
  e.relative_resolution = resolution;
  auto survives = [&](EnvelopeKind kind, double size) {
    ++e.runs;
    return run(kind, size);
  };
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (!survives(EnvelopeKind::kTilt, 0)) {
    e.stands_still = false;
    for (EnvelopeBound* b : {&e.tilt_rad, &e.cg_shift_rad, &e.push_rad_s}) b->smallest_fallen = 0;
    return e;
  }
  auto search = [&](EnvelopeKind kind, double first, double cap) {
    EnvelopeBound b;
    double lo = 0, hi = first;
    // Bracket: double until a run falls, or the cap stays up.
    while (survives(kind, hi)) {
      lo = hi;
      if (hi >= cap) {
        b.largest_survived = cap;
        b.smallest_fallen = kInf;
        b.capped = true;
        return b;
      }
      hi = std::min(2 * hi, cap);
    }
    // Bisect (geometrically once lo > 0) until hi <= (1 + resolution) lo.
    // Below 1e-6 of `first` the loop is taken to survive nothing of this kind.
    while (lo == 0 ? hi > 1e-6 * first : hi > (1 + resolution) * lo) {
      const double mid = lo == 0 ? 0.5 * hi : std::sqrt(lo * hi);
      (survives(kind, mid) ? lo : hi) = mid;
    }
    b.largest_survived = lo;
    b.smallest_fallen = hi;
    return b;
  };
  e.tilt_rad = search(EnvelopeKind::kTilt, 0.05, 1.5);
  e.cg_shift_rad = search(EnvelopeKind::kCgShift, 0.05, 1.5);
  e.push_rad_s = search(EnvelopeKind::kPush, 0.5, 100);
  return e;
}

Envelope find_envelope(const BalanceDesign& design, const RobotParams& plant,
                       const SimulationParams& sim, const ClosedLoopOptions& options,
                       double resolution) {
  return search_envelope(
      [&](EnvelopeKind kind, double size) {
        return simulate_closed_loop(design, plant, sim, envelope_scenario(kind, size), options)
            .stayed_up;
      },
      resolution);
}

}  // namespace boram
