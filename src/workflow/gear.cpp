#include "workflow/gear.hpp"

#include <fmt/format.h>

#include <cmath>

#include "core/constants.hpp"
#include "core/error.hpp"
#include "workflow/wheel.hpp"

namespace boram::workflow {
namespace {

struct Step {
  double duty = 0, begin_s = 0, end_s = 0;
};

// The stretches of constant non-zero duty in a duty column.
std::vector<Step> steps_of(const Log& log, const std::vector<double>& duty) {
  std::vector<Step> out;
  for (std::size_t i = 0; i < duty.size();) {
    if (duty[i] == 0) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < duty.size() && duty[j + 1] == duty[i]) ++j;
    out.push_back({duty[i], log.t_s[i], log.t_s[j]});
    i = j + 1;
  }
  return out;
}

std::vector<double> angles(const Log& log, const std::string& wheel) {
  const auto& counts = wheel_counts(log, wheel);
  const double q = kTwoPi / log.encoder_cpr;
  std::vector<double> out;
  out.reserve(counts.size());
  for (auto c : counts) out.push_back(static_cast<double>(c) * q);
  return out;
}

const std::vector<double>& duty_column(const Log& log, const std::string& wheel) {
  const auto& d = wheel == "left" ? log.duty_left : log.duty_right;
  if (d.empty()) {
    throw Error(
        fmt::format("{}: no duty_{} column: the steps are found from the duty", log.path, wheel));
  }
  return d;
}

}  // namespace

bool is_lift_log(const Log& log) {
  return log.experiment == "torque-speed" && log.meta("load_wheel") &&
         log.meta_number("load_mass_kg").value_or(0) > 0;
}

GearAnalysis analyse_gear(const Log& lift, const std::vector<Log>& unloaded,
                          const ParamSet& params) {
  GearAnalysis a;
  if (lift.experiment != "torque-speed") {
    throw Error(fmt::format("{}: experiment = {}, not a lift (a torque-speed log with a load)",
                            lift.path, lift.experiment));
  }
  auto mass = lift.meta_number("load_mass_kg");
  auto radius = lift.meta_number("pulley_radius_m");
  if (!mass || !(*mass > 0)) {
    throw Error(
        fmt::format("{}: missing metadata 'load_mass_kg' (the lifted weight, kg): not a "
                    "lift log (experiments/lift.toml)",
                    lift.meta_where("load_mass_kg")));
  }
  if (!radius || !(*radius > 0)) {
    throw Error(
        fmt::format("{}: missing metadata 'pulley_radius_m' (the rim the string winds "
                    "on, m)",
                    lift.meta_where("pulley_radius_m")));
  }
  double sign = -1;
  if (auto s = lift.meta_number("load_torque_sign")) {
    if (*s != 1 && *s != -1) {
      throw Error(fmt::format("{}: load_torque_sign must be 1 or -1, got {}",
                              lift.meta_where("load_torque_sign"), *s));
    }
    sign = *s;
  }
  if (auto w = lift.meta("load_wheel")) {
    if (*w != "left" && *w != "right") {
      throw Error(fmt::format("{}: load_wheel must be left or right, got '{}'",
                              lift.meta_where("load_wheel"), *w));
    }
    a.wheel = *w;
  } else {
    throw Error(fmt::format("{}: missing metadata 'load_wheel' (the wheel the weight hangs on)",
                            lift.meta_where("load_wheel")));
  }
  if (!(lift.encoder_cpr > 0)) {
    throw Error(fmt::format("{}: encoder_cpr must be positive", lift.path));
  }
  const double q = kTwoPi / lift.encoder_cpr;
  const auto lift_steps = steps_of(lift, duty_column(lift, a.wheel));
  if (lift_steps.empty())
    throw Error(fmt::format("{}: no step found (the duty is zero)", lift.path));
  if (lift_steps.size() > 1) {
    a.warnings.push_back(fmt::format("{}: {} steps; only the first (duty {}) is the lift",
                                     lift.path, lift_steps.size(), lift_steps.front().duty));
  }
  const Step ls = lift_steps.front();
  a.duty = ls.duty;
  if (ls.duty * sign >= 0) {
    throw Error(
        fmt::format("{}: the step at duty {} does not lift the weight (load_torque_sign "
                    "{}: {} duty lifts it)",
                    lift.path, ls.duty, sign, sign < 0 ? "positive" : "negative"));
  }
  const double dir = ls.duty > 0 ? 1 : -1;
  auto signed_angles = [dir](std::vector<double> v) {
    for (double& x : v) x *= dir;
    return v;
  };
  a.lift = steady_speed(lift.t_s, signed_angles(angles(lift, a.wheel)), ls.begin_s, ls.end_s, q);
  auto unsteady = [&](const std::string& what, const SteadySpeed& s, const Step& step,
                      const std::string& why) {
    return Error(
        fmt::format("{} ({} wheel): {} at duty {} never reached a steady speed ({:.4g} rad/s over "
                    "{:.3g}-{:.3g} s, the step {:.3g}-{:.3g} s): {}",
                    what, a.wheel, lift.path == what ? "the lift" : "the unloaded step", step.duty,
                    s.speed_rad_s, s.begin_s, s.end_s, step.begin_s, step.end_s, why));
  };
  if (!a.lift.steady && !(a.lift.speed_rad_s > 4 * a.lift.speed_rad_s_stddev)) {
    // steady_speed's other condition: turning forward, beyond 4 sigma.
    throw unsteady(lift.path, a.lift, ls,
                   fmt::format("the weight was not lifted ({:+.3g} +- {:.2g} rad/s, not forward "
                               "by more than 4 sigma); a lighter weight or a higher duty",
                               a.lift.speed_rad_s, a.lift.speed_rad_s_stddev));
  }
  if (!a.lift.steady) {
    throw unsteady(lift.path, a.lift, ls,
                   fmt::format("its second half {:+.3g} +- {:.2g} rad/s faster than the first; a "
                               "longer step or a lighter weight",
                               a.lift.drift_rad_s, a.lift.drift_rad_s_stddev));
  }
  // The reference: the same wheel's unloaded step at the same duty.
  bool found = false;
  Step unloaded_step;
  for (const Log& log : unloaded) {
    if (log.meta_number("load_mass_kg").value_or(0) > 0) continue;
    if (log.experiment != "torque-speed" || !(log.encoder_cpr > 0)) continue;
    const auto& d = a.wheel == "left" ? log.duty_left : log.duty_right;
    if (d.empty()) continue;
    for (const Step& s : steps_of(log, d)) {
      if (std::abs(s.duty - ls.duty) > 1e-6) continue;
      a.unloaded = steady_speed(log.t_s, signed_angles(angles(log, a.wheel)), s.begin_s, s.end_s,
                                kTwoPi / log.encoder_cpr);
      if (!a.unloaded.steady) {
        throw unsteady(log.path, a.unloaded, s,
                       fmt::format("its second half {:+.3g} +- {:.2g} rad/s faster than the first",
                                   a.unloaded.drift_rad_s, a.unloaded.drift_rad_s_stddev));
      }
      unloaded_step = s;
      a.unloaded_log = log.path;
      found = true;
      break;
    }
    if (found) break;
  }
  if (!found) {
    throw Error(fmt::format(
        "no unloaded torque-speed step at duty {} on the {} wheel in the logs given (the lift "
        "{} needs one as its reference: experiments/torque-speed-31370.toml)",
        ls.duty, a.wheel, lift.path));
  }
  auto need = [&](std::string_view key, const char* why) {
    if (!params.has(key)) {
      throw Error(fmt::format("missing {} in {} ({})", key, params.files(), why));
    }
    a.sources.emplace_back(std::string(key), params.where(key));
    return params.number(key);
  };
  auto maybe = [&](std::string_view key) { return params.optional_number(key).value_or(0); };
  GearInputs& in = a.inputs;
  in.load_mass_kg = *mass;
  in.pulley_radius_m = *radius;
  in.gravity_m_s2 = gravity_m_s2(params);
  in.unloaded_speed_rad_s = a.unloaded.speed_rad_s;
  in.unloaded_speed_rad_s_stddev = a.unloaded.speed_rad_s_stddev;
  in.lift_speed_rad_s = a.lift.speed_rad_s;
  in.lift_speed_rad_s_stddev = a.lift.speed_rad_s_stddev;
  in.equivalent_inertia_kgm2 = need("motor.inertia_kgm2", "boram fit drop-weight --write-params");
  in.equivalent_inertia_kgm2_stddev = maybe("motor.inertia_kgm2_stddev");
  in.equivalent_friction_Nm =
      need("motor.friction_torque_Nm", "boram fit drop-weight --write-params");
  in.equivalent_friction_Nm_stddev = maybe("motor.friction_torque_Nm_stddev");
  in.apparent_damping_Nm_s_per_rad =
      need("drive_model.damping_Nm_s_per_rad", "boram fit motor --write-params");
  in.apparent_damping_Nm_s_per_rad_stddev = maybe("drive_model.damping_Nm_s_per_rad_stddev");
  in.apparent_torque_per_volt_Nm_per_V =
      need("drive_model.torque_per_volt_Nm_per_V", "boram fit motor --write-params");
  in.apparent_torque_per_volt_Nm_per_V_stddev =
      maybe("drive_model.torque_per_volt_Nm_per_V_stddev");
  if (params.has("motor.measured_torque_constant_Nm_per_A")) {
    in.K_Nm_per_A = need("motor.measured_torque_constant_Nm_per_A", "boram fit back-emf");
    in.K_Nm_per_A_stddev = maybe("motor.measured_torque_constant_Nm_per_A_stddev");
  } else {
    in.K_Nm_per_A = need("motor.torque_constant_Nm_per_A",
                         "boram fit back-emf --write-params or boram fit motor --write-params");
    in.K_Nm_per_A_stddev = maybe("motor.torque_constant_Nm_per_A_stddev");
  }
  std::string wheel_from;
  if (auto jw = wheel_own_inertia_kgm2(params, &wheel_from)) {
    in.wheel_inertia_kgm2 = *jw;
    a.sources.emplace_back("wheel.inertia_kgm2", wheel_from);
  } else {
    throw Error(
        fmt::format("missing wheel.mass_kg and wheel.radius_m, or wheel.inertia_kgm2, in {} "
                    "(J_w = m r^2 / 2, the wheel's own inertia)",
                    params.files()));
  }
  // Settled: the window starts at least 5 time constants into each step
  // (the transient below e^-5 of the change), the time constant about
  // (J' + m r_p^2) / D_app lifting and J' / D_app unloaded.
  const double T_lift =
      (in.equivalent_inertia_kgm2 + *mass * *radius * *radius) / in.apparent_damping_Nm_s_per_rad;
  const double T_free = in.equivalent_inertia_kgm2 / in.apparent_damping_Nm_s_per_rad;
  if (a.lift.begin_s - ls.begin_s < 5 * T_lift) {
    throw unsteady(lift.path, a.lift, ls,
                   fmt::format("the settled window starts {:.3g} s into the step, under 5 time "
                               "constants (5 x {:.3g} s); a step of at least {:.3g} s",
                               a.lift.begin_s - ls.begin_s, T_lift, 5 * T_lift / 0.4));
  }
  if (a.unloaded.begin_s - unloaded_step.begin_s < 5 * T_free) {
    throw unsteady(a.unloaded_log, a.unloaded, unloaded_step,
                   fmt::format("the settled window starts {:.3g} s into the step, under 5 time "
                               "constants (5 x {:.3g} s)",
                               a.unloaded.begin_s - unloaded_step.begin_s, T_free));
  }
  try {
    a.fit = solve_gear(in);
  } catch (const Error& e) {
    throw e.within(fmt::format("{} ({} wheel, duty {})", lift.path, a.wheel, ls.duty));
  }
  return a;
}

std::optional<double> wheel_own_inertia_kgm2(const ParamSet& params, std::string* where) {
  if (auto jw = params.optional_number("wheel.inertia_kgm2")) {
    if (where) *where = params.where("wheel.inertia_kgm2");
    return *jw;
  }
  auto m = params.optional_number("wheel.mass_kg");
  auto r = params.optional_number("wheel.radius_m");
  if (!m || !r) return std::nullopt;
  if (where) {
    *where = fmt::format("m r^2 / 2 of wheel.mass_kg ({}) and wheel.radius_m ({})",
                         params.where("wheel.mass_kg"), params.where("wheel.radius_m"));
  }
  return 0.5 * *m * *r * *r;
}

std::optional<GearReading> read_for_gear(const MotorModelAnalysis& a, const ParamSet& params,
                                         std::vector<std::string>* warnings) {
  const StructureFit& best = a.fit.candidates[a.fit.chosen];
  GearInputs in;
  in.equivalent_inertia_kgm2 = a.mech.inertia_kgm2;
  in.equivalent_friction_Nm = a.mech.friction_torque_Nm;
  in.apparent_damping_Nm_s_per_rad = a.fit.identifiability.damping_Nm_s_per_rad;
  in.apparent_torque_per_volt_Nm_per_V = a.fit.identifiability.torque_per_volt_Nm_per_V;
  for (const FittedValue& v : best.values) {
    if (v.name == "K_Nm_per_A") in.K_Nm_per_A = v.value;
  }
  GearReading g;
  if (auto jw = wheel_own_inertia_kgm2(params, &g.wheel_from)) {
    in.wheel_inertia_kgm2 = *jw;
  } else {
    g.wheel_from = "not given (wheel.mass_kg and wheel.radius_m): J_w = 0";
  }
  try {
    if (auto eta = params.optional_number("motor.gear_efficiency")) {
      g.eta = *eta;
      g.eta_stddev = params.optional_number("motor.gear_efficiency_stddev").value_or(0);
      g.eta_where = params.where("motor.gear_efficiency");
      g.at_eta = gear_values_at(in, *eta);
    } else {
      double eta_min = kDefaultGearEfficiencyMin;
      g.range_from = fmt::format("the default {}", kDefaultGearEfficiencyMin);
      if (auto m = params.optional_number("motor.gear_efficiency_min")) {
        eta_min = *m;
        g.range_from = fmt::format("motor.gear_efficiency_min ({})",
                                   params.where("motor.gear_efficiency_min"));
      }
      g.range = gear_value_range(in, eta_min);
    }
  } catch (const Error& e) {
    if (warnings) {
      warnings->push_back(fmt::format("the values are not read for a lossy gear: {}", e.what()));
    }
    return std::nullopt;
  }
  return g;
}

std::string describe(const GearReading& g) {
  if (g.eta) {
    const GearValues& v = g.at_eta;
    return fmt::format(
        "The gear's efficiency is {:.4g} +- {:.2g} ({}): the values above are a lossless gear's, "
        "and for that efficiency J is {:.5g} kg m^2, tau_f {:.5g} N m, R {:.5g} ohm, K^2/R {:.5g} "
        "N m s/rad and the torque per volt {:.5g} N m/V.",
        *g.eta, g.eta_stddev, g.eta_where, v.inertia_kgm2, v.friction_torque_Nm, v.resistance_ohm,
        v.damping_Nm_s_per_rad, v.torque_per_volt_Nm_per_V);
  }
  const GearValues &lo = g.range.low, &hi = g.range.high;
  return fmt::format(
      "The gear's efficiency eta is not measured (a lift and boram fit gear measure it): the "
      "values and standard deviations above are those of a lossless gear, which these runs cannot "
      "tell from a lossy one. For eta in [{:.2g}, 1] ({}), J is in [{:.5g}, {:.5g}] kg m^2, tau_f "
      "in [{:.5g}, {:.5g}] N m, R in [{:.5g}, {:.5g}] ohm, K^2/R in [{:.5g}, {:.5g}] N m s/rad "
      "and the torque per volt in [{:.5g}, {:.5g}] N m/V (J_w {}).",
      g.range.eta_min, g.range_from, lo.inertia_kgm2, hi.inertia_kgm2, lo.friction_torque_Nm,
      hi.friction_torque_Nm, lo.resistance_ohm, hi.resistance_ohm, lo.damping_Nm_s_per_rad,
      hi.damping_Nm_s_per_rad, lo.torque_per_volt_Nm_per_V, hi.torque_per_volt_Nm_per_V,
      g.wheel_from);
}

}  // namespace boram::workflow
