#include "core/gear_efficiency.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "core/error.hpp"

namespace boram {
namespace {

// The least-squares line through (t, angle) over [a, b].
struct Line {
  std::size_t n = 0;
  double slope = 0, slope_stddev = 0, rmse = 0, span = 0;
};
Line fit_line(const std::vector<double>& t, const std::vector<double>& y, double a, double b,
              double q) {
  Line out;
  double st = 0, sy = 0, t0 = -1, t1 = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] < a || t[i] > b) continue;
    if (out.n == 0) t0 = t[i];
    t1 = t[i];
    ++out.n;
    st += t[i];
    sy += y[i];
  }
  if (out.n < 3) return out;
  const double n = static_cast<double>(out.n), tm = st / n, ym = sy / n;
  double stt = 0, sty = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] < a || t[i] > b) continue;
    stt += (t[i] - tm) * (t[i] - tm);
    sty += (t[i] - tm) * (y[i] - ym);
  }
  out.slope = sty / stt;
  double rss = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] < a || t[i] > b) continue;
    const double e = y[i] - ym - out.slope * (t[i] - tm);
    rss += e * e;
  }
  out.rmse = std::sqrt(rss / n);
  out.span = t1 - t0;
  // The line's own spread, and the quantisation of its two ends: each end
  // anywhere within a count, q / sqrt(12) each, over the window's length.
  const double own = std::sqrt(rss / (n - 2) / stt);
  const double quantisation = q / (std::sqrt(6.0) * out.span);
  out.slope_stddev = std::hypot(own, quantisation);
  return out;
}

}  // namespace

SteadySpeed steady_speed(const std::vector<double>& t, const std::vector<double>& angle,
                         double begin, double end, double q, double settle_fraction) {
  SteadySpeed s;
  s.begin_s = begin + settle_fraction * (end - begin);
  s.end_s = end;
  const Line all = fit_line(t, angle, s.begin_s, s.end_s, q);
  s.samples = all.n;
  if (all.n < 6 || !(all.span > 0)) return s;
  s.speed_rad_s = all.slope;
  s.speed_rad_s_stddev = all.slope_stddev;
  s.rmse_counts = all.rmse / q;
  const double mid = 0.5 * (s.begin_s + s.end_s);
  const Line first = fit_line(t, angle, s.begin_s, mid, q);
  const Line second = fit_line(t, angle, mid, s.end_s, q);
  if (first.n < 3 || second.n < 3) return s;
  s.drift_rad_s = second.slope - first.slope;
  s.drift_rad_s_stddev = std::hypot(first.slope_stddev, second.slope_stddev);
  s.steady = std::abs(s.drift_rad_s) <= 4 * s.drift_rad_s_stddev &&
             s.speed_rad_s > 4 * s.speed_rad_s_stddev;
  return s;
}

namespace {

// The inputs the standard deviations propagate from, in this order.
enum Input { kW0, kWl, kJp, kTfp, kDapp, kTpv, kK, kMix, kInputs };
// The outputs, in this order.
enum Output { kDf, kEta, kJr, kJ, kTf, kDamp, kR, kTpvOut, kJd, kTfFwd, kTpvFwd, kOutputs };

// Every value for a gear of efficiency eta (docs/drop-weight.md, "Lifting
// the weight"): J_r = eta (J' - J_w), tau_f = eta tau_f', the driving
// direction's J_d = J_w + eta J_r, and, from fit motor's D_app = D_drive (1 +
// u (rho - 1)), D_drive = eta K^2/R = D_app J_d / (J' (1 + u (rho - 1))).
GearValues values_at(double Jw, double Jp, double tau_fp, double D_app, double tpv, double K,
                     double mix, double eta) {
  GearValues v;
  v.eta = eta;
  v.rotor_inertia_kgm2 = eta * (Jp - Jw);
  v.inertia_kgm2 = Jw + v.rotor_inertia_kgm2;
  v.friction_torque_Nm = eta * tau_fp;
  v.forward_inertia_kgm2 = Jw + eta * v.rotor_inertia_kgm2;
  const double Jr = v.rotor_inertia_kgm2;
  const double rho = (Jr + Jw / eta) / (Jr + eta * Jw);
  const double dilation = 1 + mix * (rho - 1);
  v.forward_damping_Nm_s_per_rad = D_app * v.forward_inertia_kgm2 / (Jp * dilation);
  v.damping_Nm_s_per_rad = v.forward_damping_Nm_s_per_rad / eta;
  v.resistance_ohm = K * K / v.damping_Nm_s_per_rad;
  // fit motor's torque per volt is (eta K/R) J' / J_d (its model turns J'
  // with the torque the wheel really gets, eta K/R per volt, over J_d).
  v.forward_torque_per_volt_Nm_per_V = tpv / dilation * v.forward_inertia_kgm2 / Jp;
  v.torque_per_volt_Nm_per_V = v.forward_torque_per_volt_Nm_per_V / eta;
  v.forward_friction_torque_Nm = eta * v.friction_torque_Nm;
  return v;
}

// The bench's inputs every reading for a gear needs: J' above J_w, and fit
// motor's K^2/R, torque per volt and K positive.
void check_bench_inputs(const GearInputs& in) {
  const double Jw = in.wheel_inertia_kgm2, Jp = in.equivalent_inertia_kgm2;
  if (!(Jp > Jw) || !(Jw >= 0)) {
    throw Error(fmt::format(
        "the drop weight's J' = {:.6g} kg m^2 must exceed the wheel's own J_w = {:.6g} kg m^2", Jp,
        Jw));
  }
  if (!(in.apparent_damping_Nm_s_per_rad > 0) || !(in.apparent_torque_per_volt_Nm_per_V > 0) ||
      !(in.K_Nm_per_A > 0)) {
    throw Error("fit motor's K^2/R, torque per volt and the back-emf K must be positive");
  }
}

std::array<double, kOutputs> evaluate(const GearInputs& in, const std::array<double, kInputs>& x,
                                      bool clip) {
  std::array<double, kOutputs> o{};
  const double load = in.load_mass_kg * in.gravity_m_s2 * in.pulley_radius_m;
  const double Jw = in.wheel_inertia_kgm2, Jp = x[kJp];
  o[kDf] = load / (x[kW0] - x[kWl]);
  // fit motor's rows mix the driven steps, whose wheel turns J_r + J_w / eta
  // per unit of rotor torque, and the braked rests, where the wheel drives
  // the rotor and it turns J_r + eta J_w: its K^2/R (and torque per volt)
  // lies between the two cases', D_app = D_drive (1 + u (rho - 1)) with rho
  // their ratio and u in [0, 1] (x[kMix]). A fixed point in eta.
  double eta = 1, dilation = 1;
  for (int it = 0; it < 60; ++it) {
    const double Jr = eta * (Jp - Jw);
    const double rho = (Jr + Jw / eta) / (Jr + eta * Jw);
    dilation = 1 + x[kMix] * (rho - 1);
    const double eta_sq = (Jp * o[kDf] * dilation / x[kDapp] - Jw) / (Jp - Jw);
    const double next = std::sqrt(std::max(eta_sq, 1e-12));
    if (std::abs(next - eta) < 1e-14) {
      eta = next;
      break;
    }
    eta = next;
  }
  o[kEta] = eta;
  if (clip) eta = std::min(eta, 1.0);
  const GearValues v = values_at(Jw, Jp, x[kTfp], x[kDapp], x[kTpv], x[kK], x[kMix], eta);
  o[kJr] = v.rotor_inertia_kgm2;
  o[kJ] = v.inertia_kgm2;
  o[kTf] = v.friction_torque_Nm;
  o[kJd] = v.forward_inertia_kgm2;
  o[kTpvFwd] = v.forward_torque_per_volt_Nm_per_V;
  o[kTfFwd] = v.forward_friction_torque_Nm;
  // The lift's own D_f, not the one eta implies: their agreement is the
  // damping residual solve_gear reports.
  o[kDamp] = o[kDf] / eta;
  o[kR] = x[kK] * x[kK] / o[kDamp];
  o[kTpvOut] = o[kTpvFwd] / eta;
  return o;
}

}  // namespace

GearFit solve_gear(const GearInputs& in) {
  const double Jw = in.wheel_inertia_kgm2, Jp = in.equivalent_inertia_kgm2;
  if (!(in.load_mass_kg > 0) || !(in.pulley_radius_m > 0) || !(in.gravity_m_s2 > 0)) {
    throw Error("the lift's load (mass, rim radius, g) must be positive");
  }
  if (!(in.lift_speed_rad_s > 0)) {
    throw Error(
        fmt::format("the weight was not lifted (steady speed {:.4g} rad/s)", in.lift_speed_rad_s));
  }
  if (!(in.unloaded_speed_rad_s > in.lift_speed_rad_s)) {
    throw Error(fmt::format(
        "the lift's steady speed {:.4g} rad/s is not below the unloaded {:.4g} rad/s at the "
        "same duty: no load torque seen",
        in.lift_speed_rad_s, in.unloaded_speed_rad_s));
  }
  check_bench_inputs(in);
  const std::array<double, kInputs> x = {in.unloaded_speed_rad_s,
                                         in.lift_speed_rad_s,
                                         Jp,
                                         in.equivalent_friction_Nm,
                                         in.apparent_damping_Nm_s_per_rad,
                                         in.apparent_torque_per_volt_Nm_per_V,
                                         in.K_Nm_per_A,
                                         0.5};
  const std::array<double, kInputs> sd = {in.unloaded_speed_rad_s_stddev,
                                          in.lift_speed_rad_s_stddev,
                                          in.equivalent_inertia_kgm2_stddev,
                                          in.equivalent_friction_Nm_stddev,
                                          in.apparent_damping_Nm_s_per_rad_stddev,
                                          in.apparent_torque_per_volt_Nm_per_V_stddev,
                                          in.K_Nm_per_A_stddev,
                                          1 / std::sqrt(12.0)};
  const auto raw = evaluate(in, x, false);
  const auto val = evaluate(in, x, true);
  // First-order propagation (central differences), the inputs independent;
  // unclipped, so that eta's error still enters the derived values at eta = 1.
  std::array<double, kOutputs> var{};
  for (int k = 0; k < kInputs; ++k) {
    if (!(sd[k] > 0)) continue;
    const double h = 1e-6 * std::max(std::abs(x[k]), sd[k]);
    auto up = x, down = x;
    up[k] += h;
    down[k] -= h;
    const auto a = evaluate(in, up, false), b = evaluate(in, down, false);
    for (int j = 0; j < kOutputs; ++j) {
      const double d = (a[j] - b[j]) / (2 * h) * sd[k];
      var[j] += d * d;
    }
  }
  auto est = [&](int j) { return Estimate{val[j], std::sqrt(var[j])}; };
  GearFit f;
  f.forward_damping = est(kDf);
  f.eta_raw = {raw[kEta], std::sqrt(var[kEta])};
  // The equation evaluate's fixed point solves, put back at its solution: a
  // solution clamped at eta^2 <= 0, or a fixed point that did not settle, is
  // none.
  const double eta_s = raw[kEta], Jr_s = eta_s * (Jp - Jw);
  const double rho_s = (Jr_s + Jw / eta_s) / (Jr_s + eta_s * Jw);
  const double lhs = Jp * raw[kDf] * (1 + x[kMix] * (rho_s - 1)) / x[kDapp];
  const double eta_sq = (lhs - Jw) / (Jp - Jw);
  if (!(eta_sq > 0) || !std::isfinite(eta_sq) ||
      !(std::abs(std::sqrt(eta_sq) - eta_s) <= 1e-9 * std::max(1.0, eta_s))) {
    throw Error(fmt::format(
        "no gear efficiency fits: J' D_f / D_app = {:.6g} kg m^2 (with fit motor's braked "
        "rows) is not above J_w = {:.6g} kg m^2, or gives no eta (the lift's damping D_f = "
        "{:.6g} N m s/rad against fit motor's {:.6g})",
        lhs, Jw, raw[kDf], x[kDapp]));
  }
  if (raw[kEta] - 3 * f.eta_raw.stddev > 1) {
    throw Error(fmt::format(
        "the gear efficiency comes out {:.4f} +- {:.4f}, above 1 by more than 3 sigma: the lift "
        "and fit motor's values do not describe one motor (a different duty, wheel or load?)",
        raw[kEta], f.eta_raw.stddev));
  }
  f.eta_clipped = raw[kEta] > 1;
  f.eta = std::min(raw[kEta], 1.0);
  f.eta_interval[0] = std::max(raw[kEta] - 2 * f.eta_raw.stddev, 0.0);
  f.eta_interval[1] = std::min(raw[kEta] + 2 * f.eta_raw.stddev, 1.0);
  f.rotor_inertia_kgm2 = est(kJr);
  f.inertia_kgm2 = est(kJ);
  f.friction_torque_Nm = est(kTf);
  f.damping_Nm_s_per_rad = est(kDamp);
  f.resistance_ohm = est(kR);
  f.torque_per_volt_Nm_per_V = est(kTpvOut);
  f.forward_inertia_kgm2 = est(kJd);
  f.forward_friction_torque_Nm = est(kTfFwd);
  f.forward_torque_per_volt_Nm_per_V = est(kTpvFwd);
  // Put back: the apparent damping fit motor should see, and the lift's balance.
  const double eta = f.eta, Jd = f.forward_inertia_kgm2.value;
  const double damp = f.damping_Nm_s_per_rad.value;
  const double Jr = f.rotor_inertia_kgm2.value;
  f.drive_brake_ratio = (Jr + Jw / eta) / (Jr + eta * Jw);
  const double dilation = 1 + 0.5 * (f.drive_brake_ratio - 1);
  f.damping_residual = damp * eta * Jp / Jd * dilation / x[kDapp] - 1;
  f.lift_residual =
      eta * damp * (x[kW0] - x[kWl]) / (in.load_mass_kg * in.gravity_m_s2 * in.pulley_radius_m) - 1;
  return f;
}

GearValues gear_values_at(const GearInputs& in, double eta) {
  const double Jw = in.wheel_inertia_kgm2, Jp = in.equivalent_inertia_kgm2;
  if (!(eta > 0) || !(eta <= 1)) {
    throw Error(fmt::format("a gear efficiency must be in (0, 1] (got {})", eta));
  }
  check_bench_inputs(in);
  return values_at(Jw, Jp, in.equivalent_friction_Nm, in.apparent_damping_Nm_s_per_rad,
                   in.apparent_torque_per_volt_Nm_per_V, in.K_Nm_per_A, 0.5, eta);
}

GearValueRange gear_value_range(const GearInputs& in, double eta_min) {
  if (!(eta_min > 0) || !(eta_min <= 1)) {
    throw Error(fmt::format("the smallest gear efficiency must be in (0, 1] (got {})", eta_min));
  }
  GearValueRange r;
  r.eta_min = eta_min;
  r.low = r.high = gear_values_at(in, 1.0);
  // A fine grid, not the two ends: the torque per volt and the damping are
  // not monotonic in eta everywhere (the braked rows' dilation).
  constexpr int kSteps = 200;
  for (int i = 0; i <= kSteps; ++i) {
    const double eta = eta_min + (1 - eta_min) * i / kSteps;
    const GearValues v = gear_values_at(in, eta);
    auto widen = [](double GearValues::*m, const GearValues& x, GearValues& lo, GearValues& hi) {
      lo.*m = std::min(lo.*m, x.*m);
      hi.*m = std::max(hi.*m, x.*m);
    };
    for (double GearValues::*m :
         {&GearValues::rotor_inertia_kgm2, &GearValues::inertia_kgm2,
          &GearValues::friction_torque_Nm, &GearValues::damping_Nm_s_per_rad,
          &GearValues::resistance_ohm, &GearValues::torque_per_volt_Nm_per_V,
          &GearValues::forward_inertia_kgm2, &GearValues::forward_friction_torque_Nm,
          &GearValues::forward_damping_Nm_s_per_rad,
          &GearValues::forward_torque_per_volt_Nm_per_V}) {
      widen(m, v, r.low, r.high);
    }
  }
  r.low.eta = eta_min;
  r.high.eta = 1;
  return r;
}

}  // namespace boram
