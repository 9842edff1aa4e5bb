#include "formats/synth_output.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>

namespace boram {

Log synth_log(const SynthRun& run, const ExperimentSpec& spec, const RobotParams& robot,
              const SimulationParams& sim, const SynthSource& source) {
  Log log;
  log.path = "<synth>";
  log.experiment = spec.experiment;
  log.encoder_cpr = sim.sensors.encoder_cpr;
  log.set_meta("sample_period_s", fmt::format("{}", 1 / spec.sample_rate_hz));
  log.set_meta("supply_V", fmt::format("{}", robot.supply_V));
  log.set_meta("pwm_hz", fmt::format("{}", spec.pwm_hz));
  if (spec.experiment == "drop-weight") {
    log.set_meta("load_mass_kg", fmt::format("{}", spec.load_mass_kg));
    log.set_meta("pulley_radius_m", fmt::format("{}", spec.pulley_radius_m));
    if (spec.emf_divider_gain > 0) {
      log.set_meta("emf_divider_gain", fmt::format("{}", spec.emf_divider_gain));
      log.set_meta("emf_wheel", spec.emf_wheel == 0 ? "left" : "right");
      log.set_meta("adc_reference_V", fmt::format("{}", sim.sensors.adc_reference_V));
    }
  }
  if (spec.experiment == "swing") {
    log.set_meta("added_mass_kg", fmt::format("{}", spec.added_mass_kg));
    log.set_meta("added_mass_distance_m", fmt::format("{}", spec.added_mass_distance_m));
  }
  if (spec.experiment == "servo") {
    log.set_meta("controller", controller_text(spec.controller));
    log.set_meta("step_rad", fmt::format("{:.9g}", run.truth.servo_step_rad));
  }
  if (spec.experiment == "torque-speed") {
    log.set_meta("step_s", fmt::format("{}", spec.step_s));
    log.set_meta("rest_s", fmt::format("{}", spec.rest_s));
    if (spec.load_mass_kg > 0) {  // a lift: positive duty winds the string up
      log.set_meta("load_mass_kg", fmt::format("{}", spec.load_mass_kg));
      log.set_meta("pulley_radius_m", fmt::format("{}", spec.pulley_radius_m));
      log.set_meta("load_torque_sign", "-1");
      log.set_meta("load_wheel", spec.drop_wheel == 0 ? "left" : "right");
    }
  }
  if (spec.experiment == "validation") {
    std::string duties, segments;
    for (std::size_t i = 0; i < spec.duties.size(); ++i) {
      duties += fmt::format("{}{}", i ? "," : "", spec.duties[i]);
      segments += fmt::format("{}{}", i ? "," : "", spec.segment_s[i]);
    }
    log.set_meta("duties", duties);
    log.set_meta("segment_s", segments);
  }
  log.set_meta("duration_s", fmt::format("{}", spec.duration_s));
  log.set_meta("source", "boram synth (simulated robot)");
  log.set_meta("experiment_file", source.experiment_file);
  log.set_meta("plant", source.plant_files);
  log.set_meta("seed", fmt::format("{}", run.truth.seed));
  const std::size_t n = run.rows.size();
  log.t_s.reserve(n);
  for (const SynthRow& r : run.rows) {
    log.t_s.push_back(r.t_s);
    log.seq.push_back(r.seq);
    log.enc_left.push_back(r.enc_left);
    log.enc_right.push_back(r.enc_right);
    log.duty_left.push_back(r.duty_left);
    log.duty_right.push_back(r.duty_right);
    log.accel_x.push_back(r.accel_x);
    log.accel_y.push_back(r.accel_y);
    log.gyro.push_back(r.gyro);
    if (r.emf_adc >= 0) log.emf_adc.push_back(r.emf_adc);
  }
  return log;
}

std::string synth_truth_toml(const SynthRun& run, const ExperimentSpec& spec, const RobotParams& p,
                             const SimulationParams& sim, const SynthSource& source) {
  const SynthTruth& t = run.truth;
  std::string out;
  auto line = [&out](const std::string& s) { out += s + "\n"; };
  line("# What the simulated robot really was for this log (boram synth).");
  line("format = \"boram-truth/1\"");
  line(fmt::format("experiment = \"{}\"", t.experiment));
  line(fmt::format("experiment_file = \"{}\"", source.experiment_file));
  line(fmt::format("plant_files = \"{}\"", source.plant_files));
  line(fmt::format("seed = {}", t.seed));
  line("");
  line("[plant]  # the values a fit should give back under the ideal motor model");
  line(fmt::format("J_kgm2 = {}", p.motor_inertia_kgm2));
  line(fmt::format("tau_f_Nm = {}", p.friction_torque_Nm));
  line(fmt::format("K_Nm_per_A = {}", p.torque_constant_Nm_per_A));
  line(fmt::format("R_ohm = {}", p.resistance_ohm));
  line(fmt::format("supply_V = {}", p.supply_V));
  line(fmt::format("pwm_hz = {}", t.pwm_hz));
  line("");
  line("[simulation]  # the hardware effects that were on");
  line(fmt::format("pwm_switching = {}", sim.drive.switching));
  line(fmt::format("pwm_decay = \"{}\"", sim.drive.slow_decay ? "slow" : "fast"));
  line(fmt::format("inductance_H = {}", sim.drive.inductance_H));
  line(fmt::format("driver_drop_V = {}", sim.drive.driver_drop_V));
  line(fmt::format("diode_drop_V = {}", sim.drive.diode_drop_V));
  if (sim.drive.drop_asymmetry_V != 0) {  // the bundled truth files predate the key
    line(fmt::format("driver_drop_asymmetry_V = {}", sim.drive.drop_asymmetry_V));
  }
  if (sim.drive.sink_diode_brake) line("brake = \"sink-diode\"");
  line(fmt::format("viscous_friction_Nm_s_per_rad = {}", sim.drive.viscous_friction_Nm_s_per_rad));
  // The effects the bundled truth files predate: written only when on.
  if (sim.drive.battery_resistance_ohm != 0) {
    line(fmt::format("battery_resistance_ohm = {}", sim.drive.battery_resistance_ohm));
  }
  if (sim.drive.driver_drop_ohm != 0) {
    line(fmt::format("driver_drop_ohm = {}", sim.drive.driver_drop_ohm));
  }
  if (sim.drive.breakaway_friction_ratio != 1) {
    line(fmt::format("breakaway_friction_ratio = {}", sim.drive.breakaway_friction_ratio));
    line(fmt::format("stribeck_speed_rad_s = {}", sim.drive.stribeck_speed_rad_s));
  }
  if (sim.gear_efficiency != 1) line(fmt::format("gear_efficiency = {}", sim.gear_efficiency));
  line(fmt::format("encoder_cpr = {}", sim.sensors.encoder_cpr));
  line(fmt::format("accel_noise_V = {}", sim.sensors.accel_noise_V));
  line(fmt::format("gyro_noise_V = {}", sim.sensors.gyro_noise_V));
  line(fmt::format("gyro_bias_drift_rad_s_per_sqrt_s = {}",
                   sim.sensors.gyro_bias_drift_rad_s_per_sqrt_s));
  line(fmt::format("sample_jitter_s = {}", sim.sensors.sample_jitter_s));
  line(fmt::format("step_s = {}", sim.step_s));
  line("");
  if (t.experiment == "drop-weight") {
    line("[drop_weight]  # eqs. 23-25 with the plant's J and tau_f");
    line(fmt::format("wheel = \"{}\"", t.wheel == 0 ? "left" : "right"));
    line(fmt::format("load_mass_kg = {}", spec.load_mass_kg));
    line(fmt::format("pulley_radius_m = {}", spec.pulley_radius_m));
    line(fmt::format("drop_m = {}", spec.drop_m));
    line(fmt::format("release_time_s = {}", t.release_time_s));
    line(fmt::format("detach_time_s = {}", t.detach_time_s));
    line(fmt::format("accel_rad_s2 = {}", t.accel_rad_s2));
    line(fmt::format("decel_rad_s2 = {}", t.decel_rad_s2));
    line(fmt::format("tau_g_Nm = {}", t.tau_g_Nm));
    if (spec.emf_divider_gain > 0) {
      line("");
      line("[back_emf]  # A5 = bias_V (1 - g) + g K w_enc through the RC low-pass");
      line(fmt::format("wheel = \"{}\"", spec.emf_wheel == 0 ? "left" : "right"));
      line(fmt::format("divider_gain = {}", spec.emf_divider_gain));
      line(fmt::format("bias_V = {}", sim.sensors.emf_bias_V));
      line(fmt::format("a5_at_zero_emf_V = {}",
                       sim.sensors.emf_bias_V * (1 - spec.emf_divider_gain)));
      line(fmt::format("filter_tau_s = {}", sim.sensors.emf_filter_tau_s));
      line(fmt::format("noise_V = {}", sim.sensors.emf_noise_V));
    }
  }
  if (t.experiment == "torque-speed") {
    if (spec.load_mass_kg > 0) {
      line("[lift]  # the weight the motor lifts at positive duty (docs/drop-weight.md)");
      line(fmt::format("wheel = \"{}\"", spec.drop_wheel == 0 ? "left" : "right"));
      line(fmt::format("load_mass_kg = {}", spec.load_mass_kg));
      line(fmt::format("pulley_radius_m = {}", spec.pulley_radius_m));
      line(fmt::format("gear_efficiency = {}", sim.gear_efficiency));
      line("");
    }
    line("# One table per step; the lines are eq. 26 with v = duty * supply_V, exact only");
    line("# without [simulation] effects.");
    for (const SynthTorqueStep& s : t.steps) {
      line("[[steps]]");
      line(fmt::format("duty = {}", s.duty));
      line(fmt::format("start_s = {}", s.start_s));
      line(fmt::format("end_s = {}", s.end_s));
      line(fmt::format("ideal_slope_Nm_s_per_rad = {}", s.ideal_slope_Nm_s_per_rad));
      line(fmt::format("ideal_intercept_Nm = {}", s.ideal_intercept_Nm));
    }
  }
  if (t.experiment == "validation") {
    line("# One table per segment: the duty on both motors over [start_s, end_s), each");
    line("# straight after the one before; after the last, braked at zero duty until");
    line(fmt::format("# duration_s = {}.", spec.duration_s));
    for (const SynthSegment& s : t.segments) {
      line("[[segments]]");
      line(fmt::format("duty = {}", s.duty));
      line(fmt::format("start_s = {}", s.start_s));
      line(fmt::format("end_s = {}", s.end_s));
    }
  }
  if (t.experiment == "imu") {
    line("[imu]  # theta(t): still, then A sin(phase), see docs/simulation.md");
    line(fmt::format("still_s = {}", spec.still_s));
    line(fmt::format("tilt_amplitude_rad = {}", spec.tilt_amplitude_rad));
    line(fmt::format("tilt_period_s = {}", spec.tilt_period_s));
    line(fmt::format("tilt_fast_period_s = {}", spec.tilt_fast_period_s));
    line(fmt::format("max_abs_theta_rad = {}", t.max_abs_theta_rad));
    line(fmt::format("gyro_bias_start_rad_s = {}", t.gyro_bias_start_rad_s));
    line(fmt::format("gyro_bias_end_rad_s = {}", t.gyro_bias_end_rad_s));
    line(fmt::format("accel_sensitivity_V_per_g = {}", sim.sensors.accel_sensitivity_V_per_g));
    line(fmt::format("accel_zero_V = {}", sim.sensors.accel_zero_V));
    line(
        fmt::format("gyro_sensitivity_V_per_rad_s = {}", sim.sensors.gyro_sensitivity_V_per_rad_s));
    line(fmt::format("gyro_null_V = {}", sim.sensors.gyro_null_V));
    line(fmt::format("adc_reference_V = {}", sim.sensors.adc_reference_V));
  }
  if (t.experiment == "swing") {
    line("[swing]  # the body that swung (docs/swing.md); the added mass as a point mass");
    line(fmt::format("inertia_kgm2 = {}  # I of the plain body, about its centre of gravity",
                     p.body_inertia_kgm2));
    line(fmt::format("cg_distance_m = {}  # l of the plain body", p.body_cg_distance_m));
    line(fmt::format("body_mass_kg = {}", p.body_mass_kg));
    line(fmt::format(
        "axle_inertia_kgm2 = {}  # I + M l^2 of the plain body",
        p.body_inertia_kgm2 + p.body_mass_kg * p.body_cg_distance_m * p.body_cg_distance_m));
    line(fmt::format("drive_inertia_kgm2 = {}  # 2 (J - m r^2 / 2), turning against the body",
                     swing_drive_inertia_kgm2(p)));
    line(fmt::format("added_mass_kg = {}", spec.added_mass_kg));
    line(fmt::format("added_mass_distance_m = {}", spec.added_mass_distance_m));
    line(fmt::format("swing_inertia_kgm2 = {}  # about the axle, this run's body and drives",
                     t.swing_inertia_kgm2));
    line(fmt::format("swing_moment_kg_m = {}  # M l of this run's body", t.swing_moment_kg_m));
    line(fmt::format("deflection_rad = {}", spec.deflection_rad));
    line(fmt::format("release_time_s = {}", t.release_time_s));
    line(fmt::format("gyro_bias_rad_s = {}", t.gyro_bias_start_rad_s));
  }
  if (t.experiment == "servo") {
    line("[servo]  # the position loop on each wheel (docs/servo.md), the true shaft angles");
    line(fmt::format("controller = \"{}\"", controller_text(spec.controller)));
    line(fmt::format("step_rad = {}  # whole encoder counts", t.servo_step_rad));
    line(fmt::format("K_Nm_per_A = {}", p.torque_constant_Nm_per_A));
    line(fmt::format("R_ohm = {}", p.resistance_ohm));
    const char* names[2] = {"left", "right"};
    for (int w = 0; w < 2; ++w) {
      const StepMetrics& m = t.servo_wheel[w];
      auto num = [](double v) { return std::isfinite(v) ? fmt::format("{}", v) : "nan"; };
      line(fmt::format("{}_overshoot_percent = {}", names[w], m.overshoot_percent));
      line(fmt::format("{}_rise_time_s = {}", names[w], num(m.rise_time_s)));
      line(fmt::format("{}_settling_time_s = {}  # nan: not within 2 % at the end", names[w],
                       num(m.settling_time_s)));
      line(fmt::format("{}_final_error_rad = {}", names[w], m.final_error_rad));
    }
  }
  return out;
}

std::string truth_path_for(const std::string& log_path) {
  std::filesystem::path p(log_path);
  p.replace_extension(".truth.toml");
  return p.string();
}

}  // namespace boram
