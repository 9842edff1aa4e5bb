#include "workflow/motor_model.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/constants.hpp"
#include "core/error.hpp"
#include "core/torque_speed.hpp"
#include "workflow/torque_speed.hpp"
#include "workflow/wheel.hpp"

namespace boram::workflow {
namespace {

DriveStructure structure_named(const std::string& name, const std::string& where) {
  for (DriveStructure s :
       {DriveStructure::kIdeal, DriveStructure::kResistiveDrop, DriveStructure::kSlowDecay,
        DriveStructure::kFastDecay, DriveStructure::kShortBrake}) {
    if (to_string(s) == name) return s;
  }
  throw Error(fmt::format(
      "{}: key 'drive_model.structure' = \"{}\": unknown drive structure (expected \"ideal\", "
      "\"resistive-drop\", \"h-bridge-slow-decay\", \"h-bridge-fast-decay\" or "
      "\"mosfet-short-brake\")",
      where, name));
}

// Starting K and R for the motor fit: the per-step fit's reference curve
// (eq. 26 with v = duty * supply_V), when the log has torque-speed steps.
void initial_from_curves(const std::vector<Log>& logs, const std::vector<MotorRun>& runs,
                         const ParamSet& params, const WheelMechanics& mech,
                         MotorModelOptions& options) {
  Mechanics m;
  m.inertia_kgm2 = mech.inertia_kgm2;
  m.friction_torque_Nm = mech.friction_torque_Nm;
  RunDefaults defaults = run_defaults(&params);
  for (std::size_t i = 0; i < logs.size(); ++i) {
    if (logs[i].experiment != "torque-speed") continue;
    try {
      const std::string wheel =
          runs[i].source.find("(left") != std::string::npos ? "left" : "right";
      TorqueSpeedFit f = fit_torque_speed(torque_speed_run(logs[i], wheel, defaults), m);
      const TorqueSpeedCurve& c = f.curves[reference_curve(f.curves)];
      options.initial_K_Nm_per_A = c.K_Nm_per_A;
      options.initial_R_ohm = c.R_ohm;
      return;
    } catch (const Error&) {
      // The per-step fit refuses some runs the motor fit takes (steps that
      // do not start from rest, a step that never moves): start elsewhere.
    }
  }
}

}  // namespace

Driver driver_of(const ParamSet& params) {
  Driver d;
  d.chip = params.optional_string("drive.driver").value_or(BORAM_L293D_NAME);
  if (d.chip != BORAM_L293D_NAME && d.chip != BORAM_TB6612_NAME) {
    throw Error(
        fmt::format("{}: key 'drive.driver' = \"{}\": unknown driver (expected \"" BORAM_L293D_NAME
                    "\" or \"" BORAM_TB6612_NAME "\")",
                    params.where("drive.driver"), d.chip));
  }
  // The TB6612FNG's data sheet: upper + lower switch, typical.
  d.on_resistance_ohm = params.optional_number("drive.driver_on_resistance_ohm")
                            .value_or(d.chip == BORAM_TB6612_NAME ? 0.5 : 0.0);
  return d;
}

std::optional<MeasuredK> measured_K(const ParamSet& params) {
  const char* key = "motor.measured_torque_constant_Nm_per_A";
  if (!params.has(key)) return std::nullopt;
  MeasuredK m;
  m.K_Nm_per_A = params.number(key);
  m.stddev = params.optional_number(std::string(key) + "_stddev").value_or(0);
  m.where = params.where(key);
  if (!(m.stddev > 0)) {
    throw Error(
        fmt::format("{}: {} needs a positive {}_stddev (how well the back-emf run knows "
                    "it)",
                    m.where, key, key));
  }
  return m;
}

bool is_motor_log(const Log& log) {
  return log.experiment == "torque-speed" || log.experiment == "validation";
}

MotorRun motor_run(const Log& log, const std::string& wheel, const ParamSet* params,
                   std::vector<std::string>* warnings) {
  if (!is_motor_log(log)) {
    throw Error(fmt::format(
        "{}: experiment = {}: the motor model is fitted and validated on torque-speed and "
        "validation logs (duty steps with the motor braked at duty 0)",
        log.path, log.experiment));
  }
  if (!(log.encoder_cpr > 0)) {
    throw Error(fmt::format("{}: encoder_cpr must be positive, got {}", log.path, log.encoder_cpr));
  }
  const auto& counts = wheel == "left" ? log.enc_left : log.enc_right;
  const auto& duty = wheel == "left" ? log.duty_left : log.duty_right;
  if (counts.empty()) throw Error(fmt::format("{}: no enc_{} column", log.path, wheel));
  if (duty.empty()) throw Error(fmt::format("{}: no duty_{} column", log.path, wheel));
  if (log.meta("load_wheel") == wheel && log.meta_number("load_mass_kg").value_or(0) > 0) {
    // A lift (experiments/lift.toml): the motor model has no hanging weight.
    throw Error(fmt::format(
        "{}: load_wheel = {}: the {} wheel lifts a weight in this log, which the motor model "
        "does not include; give the lift to boram fit gear (or fit the other wheel)",
        log.meta_where("load_wheel"), wheel, wheel));
  }
  MotorRun r;
  r.source = fmt::format("{} ({} wheel)", log.path, wheel);
  r.t_s = log.t_s;
  r.duty = duty;
  r.encoder_resolution_rad = kTwoPi / log.encoder_cpr;
  for (std::int64_t c : counts)
    r.angle_rad.push_back(static_cast<double>(c) * r.encoder_resolution_rad);
  const bool file_has_supply = params != nullptr && params->has("drive.supply_V");
  const double file_supply = file_has_supply ? params->number("drive.supply_V") : 0.0;
  if (auto v = log.meta_number("supply_V")) {
    r.supply_V = *v;
    if (file_has_supply && std::abs(file_supply - *v) > 1e-9 * std::abs(*v) &&
        warnings != nullptr) {
      warnings->push_back(fmt::format(
          "{}: the log's supply_V = {} V differs from drive.supply_V = {} V ({}); using the "
          "log's, as it records the run",
          log.path, *v, file_supply, params->where("drive.supply_V")));
    }
  } else if (file_has_supply) {
    r.supply_V = file_supply;
  } else {
    throw Error(fmt::format(
        "{}: missing metadata 'supply_V' (the voltage at full duty), and no drive.supply_V in the "
        "parameter files",
        log.path));
  }
  if (auto f = log.meta_number("pwm_hz")) {
    r.pwm_hz = *f;
  } else if (auto fp = params != nullptr ? params->optional_number("drive.pwm_hz") : std::nullopt) {
    r.pwm_hz = *fp;
  } else {
    throw Error(fmt::format(
        "{}: missing metadata 'pwm_hz', and no drive.pwm_hz in the parameter files: the drive "
        "model depends on the PWM frequency",
        log.path));
  }
  r.zero_duty = ZeroDuty::kBrake;
  return r;
}

MotorModelAnalysis analyse_motor_model(const std::vector<Log>& logs, const ParamSet& params,
                                       const MotorModelRequest& request) {
  if (logs.empty()) throw Error("fit motor needs at least one torque-speed or validation log");
  MotorModelAnalysis a;
  a.mech.inertia_kgm2 = params.number("motor.inertia_kgm2");
  a.mech.friction_torque_Nm = params.number("motor.friction_torque_Nm");
  a.mech.viscous_friction_Nm_s_per_rad =
      params.optional_number("motor.viscous_friction_Nm_s_per_rad").value_or(0);
  for (const Log& log : logs) {
    a.runs.push_back(motor_run(log, choose_wheel(log, request.wheel), &params, &a.warnings));
  }
  MotorModelOptions options;
  options.structures = request.structures;
  const Driver driver = driver_of(params);
  if (driver.chip == BORAM_TB6612_NAME) {
    // A MOSFET bridge: its short brake replaces the paper's ideal drive (the
    // ideal drive is the short brake with R_on = 0) and a drop it does not
    // have; the L293D's decay paths stay as alternatives the BIC can take.
    options.driver_on_resistance_ohm = driver.on_resistance_ohm;
    std::vector<DriveStructure> kept;
    for (DriveStructure s : options.structures) {
      if (s == DriveStructure::kIdeal) s = DriveStructure::kShortBrake;
      if (s != DriveStructure::kResistiveDrop &&
          std::find(kept.begin(), kept.end(), s) == kept.end()) {
        kept.push_back(s);
      }
    }
    options.structures = kept;
  }
  if (!request.pin_measured_K) {
    a.K_pin.reset();
  } else if (request.measured_K_Nm_per_A) {
    a.K_pin = MeasuredK{*request.measured_K_Nm_per_A, request.measured_K_Nm_per_A_stddev,
                        "--measured-K-Nm-per-A"};
  } else {
    a.K_pin = measured_K(params);
  }
  if (a.K_pin) {
    options.measured_K_Nm_per_A = a.K_pin->K_Nm_per_A;
    options.measured_K_Nm_per_A_stddev = a.K_pin->stddev;
  }
  initial_from_curves(logs, a.runs, params, a.mech, options);
  try {
    a.fit = fit_motor_model(a.runs, a.mech, options);
  } catch (const Error& e) {
    throw e.noted(fmt::format(" (J and tau_f from {})", params.files()));
  }
  a.warnings.insert(a.warnings.end(), a.fit.warnings.begin(), a.fit.warnings.end());
  return a;
}

WheelPairAnalysis analyse_both_wheels(const std::vector<Log>& logs, const ParamSet& params,
                                      const MotorModelRequest& request) {
  if (logs.empty()) throw Error("fit motor needs at least one torque-speed or validation log");
  WheelPairAnalysis p;
  p.reference = choose_wheel(logs.front(), std::nullopt) == "left" ? 0 : 1;
  // A measured K is one motor's, and the wheel it pins has the best K and R:
  // that wheel is the reference when the files record it
  // (provenance.back_emf.wheel, with the files' measured K).
  if (!request.measured_K_Nm_per_A && measured_K(params)) {
    if (auto w = params.optional_string("provenance.back_emf.wheel")) {
      if (*w == "left" || *w == "right") p.reference = *w == "left" ? 0 : 1;
    }
  }
  const std::size_t other = 1 - p.reference, pinned = p.reference;
  MotorModelRequest r = request;
  r.wheel = p.reference == 0 ? "left" : "right";
  r.pin_measured_K = pinned == p.reference;
  p.wheel[p.reference] = analyse_motor_model(logs, params, r);
  const MotorModelFit& ref = p.wheel[p.reference].fit;
  r.wheel = other == 0 ? "left" : "right";
  r.structures = {ref.candidates[ref.chosen].structure};
  r.pin_measured_K = pinned == other;
  p.wheel[other] = analyse_motor_model(logs, params, r);
  const Identifiability& left = p.wheel[0].fit.identifiability;
  const Identifiability& right = p.wheel[1].fit.identifiability;
  auto relative = [](double sd, double value) { return value > 0 ? sd / value : 0.0; };
  p.torque_per_volt_mismatch = right.torque_per_volt_Nm_per_V / left.torque_per_volt_Nm_per_V - 1;
  p.torque_per_volt_mismatch_stddev =
      (1 + p.torque_per_volt_mismatch) *
      std::hypot(relative(left.torque_per_volt_Nm_per_V_stddev, left.torque_per_volt_Nm_per_V),
                 relative(right.torque_per_volt_Nm_per_V_stddev, right.torque_per_volt_Nm_per_V));
  p.damping_mismatch = right.damping_Nm_s_per_rad / left.damping_Nm_s_per_rad - 1;
  p.damping_mismatch_stddev =
      (1 + p.damping_mismatch) *
      std::hypot(relative(left.damping_Nm_s_per_rad_stddev, left.damping_Nm_s_per_rad),
                 relative(right.damping_Nm_s_per_rad_stddev, right.damping_Nm_s_per_rad));
  for (std::size_t d = 0; d < 2; ++d) {
    p.dead_band_difference_duty[d] =
        p.wheel[1].fit.dead_band_duty[d] - p.wheel[0].fit.dead_band_duty[d];
  }
  return p;
}

bool has_per_wheel_drive(const ParamSet& params) {
  return params.has("drive_model.left.torque_constant_Nm_per_A") &&
         params.has("drive_model.left.resistance_ohm") &&
         params.has("drive_model.right.torque_constant_Nm_per_A") &&
         params.has("drive_model.right.resistance_ohm");
}

WheelModel wheel_model(const ParamSet& params, const std::string& wheel) {
  WheelModel w;
  w.motor.K_Nm_per_A = params.number("motor.torque_constant_Nm_per_A");
  w.motor.R_ohm = params.number("motor.resistance_ohm");
  w.inertia_kgm2 = params.number("motor.inertia_kgm2");
  w.friction_torque_Nm = params.number("motor.friction_torque_Nm");
  w.viscous_friction_Nm_s_per_rad =
      params.optional_number("motor.viscous_friction_Nm_s_per_rad").value_or(0);
  w.supply_V = params.number("drive.supply_V");
  const std::optional<std::string> name = params.optional_string("drive_model.structure");
  if (!name) {
    w.drive.ideal = true;
    return w;
  }
  const DriveStructure s = structure_named(*name, params.where("drive_model.structure"));
  w.drive.ideal = s == DriveStructure::kIdeal;
  w.drive.decay = s == DriveStructure::kFastDecay ? DecayMode::kFast : DecayMode::kSlow;
  if (s == DriveStructure::kShortBrake) {
    w.drive.decay = DecayMode::kShortBrake;
    w.drive.on_resistance_ohm =
        params.optional_number("drive_model.driver_on_resistance_ohm").value_or(0);
  }
  w.drive.driver_drop_V = params.optional_number("drive_model.driver_drop_V").value_or(0);
  w.drive.diode_drop_V = params.optional_number("drive_model.diode_drop_V").value_or(0);
  w.drive.inductance_H = params.optional_number("drive_model.inductance_H").value_or(0);
  w.drive.drop_asymmetry_V =
      params.optional_number("drive_model.driver_drop_asymmetry_V").value_or(0);
  w.drive.brake_drop_V = params.optional_number("drive_model.brake_drop_V").value_or(0);
  if (!wheel.empty() && has_per_wheel_drive(params)) {
    const std::string prefix = "drive_model." + wheel + ".";
    w.motor.K_Nm_per_A = params.number(prefix + "torque_constant_Nm_per_A");
    w.motor.R_ohm = params.number(prefix + "resistance_ohm");
    w.drive.driver_drop_V =
        params.optional_number(prefix + "driver_drop_V").value_or(w.drive.driver_drop_V);
    w.drive.diode_drop_V =
        params.optional_number(prefix + "diode_drop_V").value_or(w.drive.diode_drop_V);
    w.drive.inductance_H =
        params.optional_number(prefix + "inductance_H").value_or(w.drive.inductance_H);
    w.drive.drop_asymmetry_V = params.optional_number(prefix + "driver_drop_asymmetry_V")
                                   .value_or(w.drive.drop_asymmetry_V);
    w.drive.brake_drop_V =
        params.optional_number(prefix + "brake_drop_V").value_or(w.drive.brake_drop_V);
  }
  if (s == DriveStructure::kResistiveDrop) w.drive.diode_drop_V = w.drive.inductance_H = 0;
  return w;
}

int validation_half_window_rows(double period_s) {
  if (!(period_s > 0)) return 1;
  return std::max(1, static_cast<int>(std::lround(kValidationHalfWindow_s / period_s)));
}

ValidationAnalysis validate_model(const std::vector<Log>& logs, const ParamSet& params,
                                  const std::optional<std::string>& wheel) {
  if (logs.empty()) throw Error("validate needs at least one log");
  ValidationAnalysis a;
  a.model = wheel_model(params);
  a.drive_description = params.optional_string("drive_model.structure").value_or("ideal");
  std::vector<SpeedComparison> parts;
  for (const Log& log : logs) {
    LogValidation v;
    v.path = log.path;
    v.wheel = choose_wheel(log, wheel);
    v.run = motor_run(log, v.wheel, &params, &a.warnings);
    WheelModel m = wheel_model(params, v.wheel);
    m.supply_V = v.run.supply_V;
    v.predicted = simulate_run(m, v.run, false);
    std::vector<double> measured(v.run.angle_rad.size());
    for (std::size_t i = 0; i < measured.size(); ++i) {
      measured[i] = v.run.angle_rad[i] - v.run.angle_rad.front();
    }
    v.run.angle_rad = measured;
    const double period_s = (v.run.t_s.back() - v.run.t_s.front()) /
                            static_cast<double>(std::max<std::size_t>(v.run.t_s.size() - 1, 1));
    v.half_window_rows = validation_half_window_rows(period_s);
    v.measured_speed_rad_s = centred_speed(v.run.t_s, measured, v.half_window_rows);
    v.predicted_speed_rad_s = centred_speed(v.run.t_s, v.predicted.angle_rad, v.half_window_rows);
    try {
      v.comparison = compare_speeds(v.measured_speed_rad_s, v.predicted_speed_rad_s);
    } catch (const Error& e) {
      throw e.within(log.path);
    }
    v.floor = quantisation_floor(v.run.t_s, v.predicted.angle_rad, v.run.encoder_resolution_rad,
                                 v.half_window_rows);
    v.rmse_over_floor = v.floor.rmse_rad_s > 0 ? v.comparison.rmse_rad_s / v.floor.rmse_rad_s
                                               : std::numeric_limits<double>::infinity();
    parts.push_back(v.comparison);
    a.logs.push_back(std::move(v));
  }
  a.pooled = pool(parts);
  double ss = 0, n = 0;
  for (const LogValidation& v : a.logs) {
    ss += static_cast<double>(v.floor.samples) * v.floor.rmse_rad_s * v.floor.rmse_rad_s;
    n += static_cast<double>(v.floor.samples);
  }
  a.pooled_floor_rmse_rad_s = n > 0 ? std::sqrt(ss / n) : 0;
  a.pooled_rmse_over_floor = a.pooled_floor_rmse_rad_s > 0
                                 ? a.pooled.rmse_rad_s / a.pooled_floor_rmse_rad_s
                                 : std::numeric_limits<double>::infinity();
  a.at_the_floor = a.pooled_rmse_over_floor <= kFloorTolerance;
  if (!a.at_the_floor) {
    a.warnings.push_back(fmt::format(
        "the model leaves {:.3g} rad/s RMS of speed residual, {:.2f} times what the encoder's "
        "quantisation alone would leave ({:.3g} rad/s): the runs hold behaviour the model does "
        "not (a brake unlike the model's, a drive structure not compared, wrong J or tau_f, or "
        "a slipping wheel); fit the motor again over these runs too, and compare its structure",
        a.pooled.rmse_rad_s, a.pooled_rmse_over_floor, a.pooled_floor_rmse_rad_s));
  }
  return a;
}

}  // namespace boram::workflow
