#include "core/drive_model.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/plant.hpp"

namespace boram {
namespace {

double sign(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

struct OffPath {
  double clamp_V;  // the voltage the current flows against while the enable pin is low
  bool generates;  // fast decay: from zero current the back-emf can drive current (|e| > clamp)
};

// While the enable pin is low in `direction`'s drive (> 0 forward).
OffPath off_path(const HBridge& d, double supply_V, double direction) {
  if (d.decay == DecayMode::kSlow)
    return {d.diode_drop_V + hbridge_drop_V(d, direction) / 2, false};
  return {supply_V + 2 * d.diode_drop_V, true};
}

// The exact periodic steady state by iterating one period of the switching
// simulation's own current law (core/plant.hpp advance_motor_current). Only
// for the cases the closed forms below do not cover (a fast-decay motor
// turned faster than its clamp voltage).
double mean_current_by_iteration(const MotorElectrical& m, const HBridge& d, double duty,
                                 double pwm_hz, double supply_V, double e) {
  const double T = 1 / pwm_hz, t_on = std::abs(duty) * T, t_off = T - t_on;
  const double v_on = sign(duty) * std::max(supply_V - hbridge_drop_V(d, duty), 0.0);
  const Connection off = d.decay == DecayMode::kSlow ? Connection::kRecirculate : Connection::kOpen;
  const double clamp_off = off_path(d, supply_V, duty).clamp_V;
  double i = 0, mean = 0;
  for (int k = 0; k < 4000; ++k) {
    const double before = i;
    double q =
        advance_motor_current(i, t_on, Connection::kSource, v_on, e, m.R_ohm, d.inductance_H, 0) *
        t_on;
    q += advance_motor_current(i, t_off, off, 0, e, m.R_ohm, d.inductance_H, clamp_off) * t_off;
    mean = q / T;
    if (k > 2 && std::abs(i - before) <= 1e-13 * (std::abs(i) + 1e-9)) break;
  }
  return mean;
}

// One duty's drive, prepared once: everything but the back-emf. The mean
// current at a back-emf e is then a few operations and at most one logarithm.
class OperatingPoint {
 public:
  OperatingPoint(const MotorElectrical& m, const HBridge& d, double duty, double pwm_hz,
                 double supply_V, bool coast)
      : m_(m),
        d_(d),
        duty_(std::clamp(duty, -1.0, 1.0)),
        pwm_hz_(pwm_hz),
        supply_V_(supply_V),
        coast_(coast) {
    if (!(m.R_ohm > 0)) {
      throw Error(fmt::format("the motor's resistance must be positive, got R = {} ohm", m.R_ohm));
    }
    if (coast_ || d_.ideal || duty_ == 0) return;
    if (!(pwm_hz > 0)) throw Error("the PWM frequency must be positive");
    mirror_ = duty_ < 0 ? -1 : 1;
    const double T = 1 / pwm_hz, a = std::abs(duty_);
    T_ = T;
    t1_ = a * T;
    t2_ = T - t1_;
    tau_ = d_.inductance_H / m_.R_ohm;
    // This direction's drop, so that the mirrored positive duty below sees it.
    d_.driver_drop_V = hbridge_drop_V(d, duty_);
    d_.drop_asymmetry_V = 0;
    v_on_ = std::max(supply_V - d_.driver_drop_V, 0.0);
    off_ = off_path(d_, supply_V, 1);
    if (tau_ > 0) {
      em1_ = std::expm1(-t1_ / tau_);  // a1 - 1
      a1_ = 1 + em1_;
      a2_ = std::exp(-t2_ / tau_);
    }
  }

  double mean_current_A(double e) const {
    const double R = m_.R_ohm;
    if (coast_) {
      // Enable low all period: no current unless the back-emf exceeds the
      // clamp of the open outputs (supply + two diodes), then through them.
      if (d_.ideal) return 0;
      const double clamp = supply_V_ + 2 * d_.diode_drop_V;
      return std::abs(e) > clamp ? (-sign(e) * clamp - e) / R : 0;
    }
    if (duty_ == 0 && !d_.ideal && d_.brake_drop_V > 0) {
      // The bipolar brake: the back-emf against a sink transistor and a clamp
      // diode (HBridge::brake_drop_V); at a steady duty of 0 the inductor
      // carries the mean current, whatever L.
      return -sign(e) * std::max(std::abs(e) - d_.brake_drop_V, 0.0) / R;
    }
    if (d_.ideal || duty_ == 0) {
      return (duty_ * supply_V_ - e) / (R + d_.on_resistance_ohm);  // eq. 6; duty 0: the brake
    }
    if (d_.decay == DecayMode::kShortBrake) {
      // On-time and short brake are one linear circuit through R + R_on: the
      // mean current is the mean voltage's, duty (Vs - drop), whatever L (the
      // inductor's mean voltage is zero), and the current may reverse.
      return (duty_ * std::max(supply_V_ - hbridge_drop_V(d_, duty_), 0.0) - e) /
             (R + d_.on_resistance_ohm);
    }
    return mirror_ * positive(mirror_ * e);
  }

 private:
  // Positive duty (a negative one is its mirror image), from the current
  // reached from zero: a spin-up's history (a second periodic solution, with
  // the current reversed all period, exists only after an overspeed).
  double positive(double e) const {
    const double R = m_.R_ohm, a = std::abs(duty_);
    const double i_on = (v_on_ - e) / R;  // where the current heads while the outputs conduct
    auto i_off = [&](double s) { return (-s * off_.clamp_V - e) / R; };  // heading while off
    if (t2_ <= 0) return i_on;                                           // 100 %: no switching
    const bool generating = off_.generates && std::abs(e) > off_.clamp_V;
    if (tau_ <= 0) {
      // No inductance: the current follows the voltage at once.
      double during_off = 0;
      const double s = sign(i_on);
      if (s != 0 && s * i_off(s) > 0) {
        during_off = i_off(s);
      } else if (generating) {
        during_off = i_off(-sign(e));
      }
      return a * i_on + (1 - a) * during_off;
    }
    const double i1 = -i_on * em1_;  // at the end of the on-time, from zero
    const double s = sign(i1);
    if (s == 0) {
      return generating ? mean_current_by_iteration(m_, d_, duty_ * mirror_, pwm_hz_, supply_V_, e)
                        : 0;
    }
    const double io = i_off(s);
    if (s * io < 0 && !generating) {
      // Discontinuous conduction: the current stops at t_z within the
      // off-time, e^(-t_z/tau) = -i_off / (i1 - i_off), and stays zero.
      const double ratio = -io / (i1 - io);
      const double t_z = -tau_ * std::log(ratio);
      if (t_z <= t2_) {
        const double q_on = i_on * t1_ + i_on * tau_ * em1_;
        const double q_off = io * t_z + tau_ * i1;
        return (q_on + q_off) / T_;
      }
    }
    // Continuous conduction with the sign s all through the off-time:
    // i0 = i_off (1 - a2) + a2 (i_on (1 - a1) + a1 i0); the mean current is
    // the mean voltage's: (duty v_on - (1 - duty) s clamp - e) / R.
    const double i0 = (io * (1 - a2_) + a2_ * i_on * (1 - a1_)) / (1 - a1_ * a2_);
    const double i1c = i_on * (1 - a1_) + a1_ * i0;
    if (s * i0 > 0 && s * i1c > 0) return (a * v_on_ - (1 - a) * s * off_.clamp_V - e) / R;
    return mean_current_by_iteration(m_, d_, duty_ * mirror_, pwm_hz_, supply_V_, e);
  }

  MotorElectrical m_;
  HBridge d_;
  double duty_, pwm_hz_, supply_V_;
  bool coast_;
  double mirror_ = 1, T_ = 0, t1_ = 0, t2_ = 0, tau_ = 0, v_on_ = 0;
  double em1_ = 0, a1_ = 1, a2_ = 1;
  OffPath off_{0, false};
};

}  // namespace

std::string to_string(DecayMode m) {
  switch (m) {
    case DecayMode::kSlow:
      return "slow";
    case DecayMode::kFast:
      return "fast";
    case DecayMode::kShortBrake:
      return "short-brake";
  }
  return "?";
}

double hbridge_drop_V(const HBridge& d, double direction) {
  return d.driver_drop_V + sign(direction) * d.drop_asymmetry_V / 2;
}

double hbridge_mean_current_A(const MotorElectrical& m, const HBridge& d, double duty,
                              double pwm_hz, double supply_V, double e, bool coast) {
  return OperatingPoint(m, d, duty, pwm_hz, supply_V, coast).mean_current_A(e);
}

double hbridge_mean_voltage_V(const MotorElectrical& m, const HBridge& d, double duty,
                              double pwm_hz, double supply_V, double e) {
  return e + m.R_ohm * hbridge_mean_current_A(m, d, duty, pwm_hz, supply_V, e);
}

double hbridge_dead_band_duty(const MotorElectrical& m, const HBridge& d, double pwm_hz,
                              double supply_V, double tau_f, double s) {
  auto stall = [&](double duty) {
    return s * m.K_Nm_per_A * hbridge_mean_current_A(m, d, s * duty, pwm_hz, supply_V, 0);
  };
  if (stall(1.0) <= tau_f) return 1.0;
  double lo = 0, hi = 1;
  for (int k = 0; k < 60; ++k) {
    const double mid = 0.5 * (lo + hi);
    (stall(mid) > tau_f ? hi : lo) = mid;
  }
  return hi;
}

double steady_speed_rad_s(const WheelModel& w, double duty, double pwm_hz) {
  const double K = w.motor.K_Nm_per_A;
  if (!(K > 0) || duty == 0) return 0;
  const double s = duty > 0 ? 1.0 : -1.0;
  // Net torque in the direction of the duty at speed s * speed.
  auto net = [&](double speed) {
    const double i =
        hbridge_mean_current_A(w.motor, w.drive, duty, pwm_hz, w.supply_V, K * s * speed);
    return s * K * i - w.friction_torque_Nm - w.viscous_friction_Nm_s_per_rad * speed;
  };
  if (net(0) <= 0) return 0;
  // Above the supply plus both clamp diodes the back-emf drives current back.
  double hi = (w.supply_V + 2 * w.drive.diode_drop_V + 1) / K;
  for (int k = 0; k < 40 && net(hi) > 0; ++k) hi *= 2;
  double lo = 0;
  for (int k = 0; k < 80; ++k) {
    const double mid = 0.5 * (lo + hi);
    (net(mid) > 0 ? lo : hi) = mid;
  }
  return s * 0.5 * (lo + hi);
}

double stall_torque_per_volt_Nm_per_V(const WheelModel& w, double pwm_hz, double direction) {
  const double K = w.motor.K_Nm_per_A;
  const double full =
      K * hbridge_mean_current_A(w.motor, w.drive, direction, pwm_hz, w.supply_V, 0);
  const double half =
      K * hbridge_mean_current_A(w.motor, w.drive, 0.5 * direction, pwm_hz, w.supply_V, 0);
  return direction * (full - half) / (0.5 * w.supply_V);
}

WheelTrace simulate_wheel(const WheelModel& w, const std::vector<double>& t_s,
                          const std::vector<double>& duty, const std::vector<double>& pwm_hz,
                          ZeroDuty zero_duty, double max_step_s, double initial_rate,
                          const std::vector<char>* reset, const std::vector<double>* measured) {
  const std::size_t n = t_s.size();
  if (duty.size() != n || pwm_hz.size() != n) {
    throw Error("simulate_wheel: the time, duty and PWM columns differ in length");
  }
  if (!(w.inertia_kgm2 > 0)) throw Error("the wheel's inertia J must be positive");
  const double K = w.motor.K_Nm_per_A, J = w.inertia_kgm2;
  const double tau_f = w.friction_torque_Nm, b = w.viscous_friction_Nm_s_per_rad;
  WheelTrace out;
  out.angle_rad.resize(n);
  out.rate_rad_s.resize(n);
  double theta = 0, rate = initial_rate;
  for (std::size_t i = 0; i < n; ++i) {
    if (reset != nullptr && measured != nullptr && (*reset)[i]) theta = (*measured)[i];
    out.angle_rad[i] = theta;
    out.rate_rad_s[i] = rate;
    if (i + 1 == n) break;
    const bool off = duty[i] == 0 && zero_duty != ZeroDuty::kBrake;
    const bool unplugged = off && zero_duty == ZeroDuty::kDisconnected;
    const OperatingPoint point(w.motor, w.drive, duty[i], pwm_hz[i], w.supply_V, off);
    auto motor_torque = [&](double omega) {
      return unplugged ? 0.0 : K * point.mean_current_A(K * omega);
    };
    const double span = t_s[i + 1] - t_s[i];
    const int steps = std::max(1, static_cast<int>(std::ceil(span / max_step_s - 1e-9)));
    const double h = span / steps;
    for (int k = 0; k < steps; ++k) {
      double s = sign(rate);
      if (s == 0) {
        // At rest: stays unless the drive overcomes the Coulomb friction.
        const double stall = motor_torque(0);
        if (std::abs(stall) <= tau_f) continue;
        s = sign(stall);
      }
      // J w_dot = tau_m(w) - s tau_f - b w, the friction's sign held over the step.
      auto accel = [&](double omega) { return (motor_torque(omega) - s * tau_f - b * omega) / J; };
      const double k1 = accel(rate);
      const double k2 = accel(rate + 0.5 * h * k1);
      const double k3 = accel(rate + 0.5 * h * k2);
      const double k4 = accel(rate + h * k3);
      double next = rate + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      theta +=
          h / 6 * (rate + 2 * (rate + 0.5 * h * k1) + 2 * (rate + 0.5 * h * k2) + (rate + h * k3));
      if (sign(next) == -s) next = 0;  // friction stops the wheel; it does not reverse it
      rate = next;
    }
  }
  return out;
}

}  // namespace boram
