// The envelope of the balancing loop (`boram simulate --envelope`): the
// largest single disturbance of each kind that the nonlinear loop of
// core/closed_loop.hpp survives within the supply. Each disturbance is
// applied alone, 1 s after standing still, with no reference step, in an 8 s
// run, and its size is found by doubling and then bisection.
//
// The host's loop is the same at any time of its run, so a bound here is
// also the bound of that disturbance at the section 10 scenario's 5 s. The
// compiled firmware's is not (boram-simrig --envelope): 1 s into its control
// loop it has balanced for 0.5 s (it arms after BB_ARM_TIME_S upright) and
// its Kalman filter is still settling, and it holds less then than at 5 s
// (docs/balancing.md, "Measured": on the paper's robot it falls with a 0.1 rad
// shift at 1 s and stays up with it at 2 s and 5 s). boram-simrig says so
// beside the bounds.
#pragma once

#include <functional>

#include "core/closed_loop.hpp"

namespace boram {

enum class EnvelopeKind {
  kTilt,     // the body knocked over by a once (theta_step_kind tilt), in rad
  kCgShift,  // the centre of gravity moved a ahead of the body axis for good, in rad
  kPush,     // a body-rate pulse of a rad/s for kEnvelopePushWidth_s
};

inline constexpr double kEnvelopeStart_s = 1.0;
inline constexpr double kEnvelopeDuration_s = 8.0;
inline constexpr double kEnvelopePushWidth_s = 0.2;  // the paper's section 10 pulse

// The run that tests a disturbance of `size`: the contract's scenario
// (theta_step_time_s = 1, x_step_m = 0, duration_s = 8, the others zero but
// the one disturbance). `simulate --scenario` on a file holding these values
// repeats it.
Scenario envelope_scenario(EnvelopeKind kind, double size);

struct EnvelopeBound {
  double largest_survived = 0;  // the envelope: the largest size that stayed up
  double smallest_fallen = 0;   // the smallest that fell (infinite when none up to the cap)
  bool capped = false;          // stayed up at the search's cap (1.5 rad, 100 rad/s)
};

struct Envelope {
  EnvelopeBound tilt_rad, cg_shift_rad, push_rad_s;
  double relative_resolution = 0;  // smallest_fallen / largest_survived - 1 at most
  int runs = 0;                    // closed-loop simulations
  bool stands_still = true;        // the undisturbed run stayed up (else every bound is 0)
};

// The search alone, on any loop: `survives(kind, size)` runs
// envelope_scenario(kind, size) and says whether the robot stayed up (the
// host simulation here, the compiled firmware in simavr in boram-simrig).
// `relative_resolution`: the bisection stops when smallest_fallen <= (1 +
// it) largest_survived.
Envelope search_envelope(const std::function<bool(EnvelopeKind, double)>& survives,
                         double relative_resolution = 0.02);

// The envelope of the host's closed loop. Throws boram::Error as
// simulate_closed_loop does.
Envelope find_envelope(const BalanceDesign& design, const RobotParams& plant_params,
                       const SimulationParams& sim, const ClosedLoopOptions& options,
                       double relative_resolution = 0.02);

}  // namespace boram
