#include "core/torque_speed_synth.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "core/constants.hpp"

namespace boram {
namespace {

double load_torque_Nm(const IdealMotor& m) {
  return m.load_torque_sign * m.load_mass_kg * m.gravity_m_s2 * m.pulley_radius_m;
}

double effective_inertia_kgm2(const IdealMotor& m) {
  return m.inertia_kgm2 + m.load_mass_kg * m.pulley_radius_m * m.pulley_radius_m;
}

// One stretch of motion in one direction (or held at rest) under constant
// inputs: J_eff w_dot = N - b w with N = torque - s tau_f.
struct Phase {
  double t_begin = 0, t_end = 0;
  double theta0 = 0, w0 = 0;
  double damping = 0;  // b = K^2/R while the bridge drives, 0 while it coasts
  double net_torque = 0;
  double inertia = 0;
  bool held = false;

  // Angle and speed `tau` seconds into the phase (closed forms).
  void at(double tau, double& theta, double& w) const {
    if (held) {
      theta = theta0;
      w = 0;
      return;
    }
    if (damping > 0) {
      double w_inf = net_torque / damping, T = inertia / damping;
      double e = -std::expm1(-tau / T);  // 1 - e^(-tau/T)
      w = w_inf + (w0 - w_inf) * (1 - e);
      theta = theta0 + w_inf * tau + (w0 - w_inf) * T * e;
    } else {
      double a = net_torque / inertia;
      w = w0 + a * tau;
      theta = theta0 + w0 * tau + 0.5 * a * tau * tau;
    }
  }
  // When the wheel stops within the phase (infinity if it does not).
  double stop_after() const {
    if (held || w0 == 0) return std::numeric_limits<double>::infinity();
    double s = w0 > 0 ? 1 : -1;
    if (damping > 0) {
      double w_inf = net_torque / damping, T = inertia / damping;
      if (w_inf * s >= 0) return std::numeric_limits<double>::infinity();
      return T * std::log((w0 - w_inf) / (-w_inf));
    }
    if (net_torque * s >= 0) return std::numeric_limits<double>::infinity();
    return -w0 * inertia / net_torque;
  }
};

// The phases covering [t_a, t_b] of a segment at constant duty, from (theta, w).
void evolve(double t_a, double t_b, double duty, bool hold_when_stopped, const IdealMotor& m,
            double supply_V, double& theta, double& w, std::vector<Phase>& out) {
  // v = duty * supply_V, 0 included: at duty 0 the back-emf drives a braking current.
  double b = duty != 0 || m.brake_at_zero_duty
                 ? m.torque_constant_Nm_per_A * m.torque_constant_Nm_per_A / m.resistance_ohm
                 : 0.0;
  double drive = duty != 0 ? m.torque_constant_Nm_per_A * duty * supply_V / m.resistance_ohm : 0.0;
  drive += load_torque_Nm(m);
  double t = t_a;
  bool stopped_here = false;
  while (t < t_b) {
    Phase p;
    p.t_begin = t;
    p.theta0 = theta;
    p.w0 = w;
    p.damping = b;
    p.inertia = effective_inertia_kgm2(m);
    if (w == 0) {
      if ((hold_when_stopped && stopped_here) || std::abs(drive) <= m.friction_torque_Nm ||
          (hold_when_stopped && duty == 0)) {
        p.held = true;
      } else {
        p.net_torque = drive - std::copysign(m.friction_torque_Nm, drive);
      }
    } else {
      p.net_torque = drive - std::copysign(m.friction_torque_Nm, w);
    }
    double stop = p.stop_after();
    p.t_end = std::min(t_b, t + stop);
    p.at(p.t_end - t, theta, w);
    if (p.t_end < t_b) {
      w = 0;  // stopped exactly here
      stopped_here = true;
    }
    out.push_back(p);
    t = p.t_end;
  }
}

SynthTrace sample(const std::vector<Phase>& phases,
                  const std::vector<std::pair<double, double>>& duty_at, double t_end,
                  double sample_period_s, int encoder_cpr) {
  SynthTrace out;
  std::size_t n = static_cast<std::size_t>(std::floor(t_end / sample_period_s + 1e-9)) + 1;
  std::size_t ph = 0, dseg = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double t = static_cast<double>(i) * sample_period_s;
    while (ph + 1 < phases.size() && t >= phases[ph].t_end) ++ph;
    while (dseg + 1 < duty_at.size() && t >= duty_at[dseg + 1].first - 1e-12) ++dseg;
    double theta = 0, w = 0;
    phases[ph].at(t - phases[ph].t_begin, theta, w);
    out.t_s.push_back(t);
    out.duty.push_back(duty_at[dseg].second);
    out.angle_rad.push_back(theta);
    out.counts.push_back(
        static_cast<std::int64_t>(std::floor(theta / (kTwoPi / static_cast<double>(encoder_cpr)))));
  }
  return out;
}

}  // namespace

SpinUp ideal_spin_up(const IdealMotor& m, double voltage_V) {
  double b = m.torque_constant_Nm_per_A * m.torque_constant_Nm_per_A / m.resistance_ohm;
  double drive = m.torque_constant_Nm_per_A * voltage_V / m.resistance_ohm + load_torque_Nm(m);
  SpinUp s;
  s.time_constant_s = effective_inertia_kgm2(m) / b;
  if (std::abs(drive) > m.friction_torque_Nm) {
    s.final_speed_rad_s = (drive - std::copysign(m.friction_torque_Nm, drive)) / b;
  }
  return s;
}

SynthTrace synthesize_torque_speed(const std::vector<SynthStep>& steps, double supply_V,
                                   double sample_period_s, int encoder_cpr, double lead_s,
                                   double angle0_rad) {
  assert(!steps.empty() && sample_period_s > 0 && encoder_cpr > 0);
  std::vector<Phase> phases;
  std::vector<std::pair<double, double>> duty_at;  // (start time, duty)
  double theta = angle0_rad, w = 0, t = 0;
  duty_at.emplace_back(0.0, 0.0);
  evolve(0, lead_s, 0, true, steps.front().motor, supply_V, theta, w, phases);
  t = lead_s;
  for (const SynthStep& s : steps) {
    duty_at.emplace_back(t, s.duty);
    evolve(t, t + s.step_s, s.duty, false, s.motor, supply_V, theta, w, phases);
    t += s.step_s;
    duty_at.emplace_back(t, 0.0);
    if (s.rest_s > 0) {
      evolve(t, t + s.rest_s, 0, true, s.motor, supply_V, theta, w, phases);
      t += s.rest_s;
    }
  }
  if (phases.empty() || phases.back().t_end < t) {
    Phase p;
    p.t_begin = p.t_end = t;
    p.theta0 = theta;
    p.held = true;
    phases.push_back(p);
  }
  return sample(phases, duty_at, t, sample_period_s, encoder_cpr);
}

SynthTrace synthesize_drop_weight(const IdealMotor& m, double drop_m, double release_s,
                                  double duration_s, double sample_period_s, int encoder_cpr,
                                  double direction, double angle0_rad,
                                  IdealDropWeightTimes* truth) {
  assert(m.load_mass_kg > 0 && m.pulley_radius_m > 0 && sample_period_s > 0);
  double s = direction >= 0 ? 1 : -1;
  // Eqs. 23-24 together: (J + m r_p^2) a1 = m g r_p - tau_f; eq. 25: J a2 = -tau_f.
  double a1 = (m.load_mass_kg * m.gravity_m_s2 * m.pulley_radius_m - m.friction_torque_Nm) /
              effective_inertia_kgm2(m);
  double a2 = -m.friction_torque_Nm / m.inertia_kgm2;
  double spin_up_s = std::sqrt(2 * (drop_m / m.pulley_radius_m) / a1);
  double detach_s = release_s + spin_up_s;
  double w_detach = a1 * spin_up_s;
  double coast_s = a2 < 0 ? -w_detach / a2 : std::numeric_limits<double>::infinity();
  if (truth != nullptr) {
    truth->accel_rad_s2 = a1;
    truth->decel_rad_s2 = a2;
    truth->detach_time_s = detach_s;
    truth->stop_time_s = detach_s + coast_s;
  }
  SynthTrace out;
  std::size_t n = static_cast<std::size_t>(std::floor(duration_s / sample_period_s + 1e-9)) + 1;
  for (std::size_t i = 0; i < n; ++i) {
    double t = static_cast<double>(i) * sample_period_s;
    double gained = 0;  // angle turned since release, in direction s
    if (t > release_s && t <= detach_s) {
      double tau = t - release_s;
      gained = 0.5 * a1 * tau * tau;
    } else if (t > detach_s) {
      double tau = std::min(t - detach_s, coast_s);
      gained = drop_m / m.pulley_radius_m + w_detach * tau + 0.5 * a2 * tau * tau;
    }
    double theta = angle0_rad + s * gained;
    out.t_s.push_back(t);
    out.duty.push_back(0);
    out.angle_rad.push_back(theta);
    out.counts.push_back(
        static_cast<std::int64_t>(std::floor(theta / (kTwoPi / static_cast<double>(encoder_cpr)))));
  }
  return out;
}

}  // namespace boram
