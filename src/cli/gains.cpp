// boram gains PARAMS... : the balancing model (eqs. 18-20), its discrete LQR
// and the firmware's gains header.
#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/lqr_options.hpp"
#include "cli/paths.hpp"
#include "cli/perturbations_out.hpp"
#include "cli/plot_option.hpp"
#include "cli/ranges.hpp"
#include "cli/robustness_out.hpp"
#include "core/balance_model.hpp"
#include "core/error.hpp"
#include "core/imu_kalman.hpp"
#include "formats/atomic_file.hpp"
#include "formats/gains_header.hpp"
#include "formats/kalman_params.hpp"
#include "formats/params.hpp"
#include "link/gains_upload.hpp"
#include "link/serial_port.hpp"
#include "present/figures.hpp"
#include "workflow/closed_loop.hpp"
#include "workflow/drive_inverse.hpp"
#include "workflow/header_sensors.hpp"

namespace boram::cli {
namespace gains_cmd {

struct GainsOptions {
  std::vector<std::string> params;
  LqrOptions lqr;
  bool json = false;
  std::string output;
  std::string check;
  std::string plot;
  bool upload = false;
  std::string port;
  int baud = 250000;
  RobustnessOptions robustness;
  PerturbationOptions perturb;
  std::string scenario;
};

nlohmann::json poles_json(const std::vector<std::complex<double>>& poles) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& z : poles) out.push_back({{"re", z.real()}, {"im", z.imag()}});
  return out;
}

// A margin that does not exist (no crossing) is infinite: JSON null.
nlohmann::json finite_or_null(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json margins_json(const LoopMargins& m) {
  return {{"gain_margin_upper", finite_or_null(m.gain_margin_upper)},
          {"gain_margin_lower", m.gain_margin_lower},
          {"phase_margin_deg", finite_or_null(m.phase_margin_deg)},
          {"delay_margin_s", finite_or_null(m.delay_margin_s)},
          {"gain_margin_upper_at_rad_s", m.gain_margin_upper_at_rad_s},
          {"gain_margin_lower_at_rad_s", m.gain_margin_lower_at_rad_s},
          {"phase_margin_at_rad_s", m.phase_margin_at_rad_s},
          {"delay_margin_at_rad_s", m.delay_margin_at_rad_s},
          {"gain_crossovers_rad_s", m.gain_crossovers_rad_s},
          {"phase_crossovers_rad_s", m.phase_crossovers_rad_s},
          {"firmware_latency_s", kFirmwareSampleToActuation_s}};
}

void print_margins(const LoopMargins& m, const std::string& loop) {
  fmt::print("\nmargins of the loop broken at the plant input (u = -K x, discrete{}):\n", loop);
  if (m.gain_margin_lower > 0) {
    fmt::print(
        "  gain margin, lower  {:>8.4g} x  ({:+.1f} dB, at {:.4g} rad/s): below it the "
        "robot falls\n",
        m.gain_margin_lower, 20 * std::log10(m.gain_margin_lower), m.gain_margin_lower_at_rad_s);
  } else {
    fmt::print("  gain margin, lower  none (the plant is stable without feedback)\n");
  }
  if (std::isfinite(m.gain_margin_upper)) {
    fmt::print("  gain margin, upper  {:>8.4g} x  ({:+.1f} dB, at {:.4g} rad/s)\n",
               m.gain_margin_upper, 20 * std::log10(m.gain_margin_upper),
               m.gain_margin_upper_at_rad_s);
  } else {
    fmt::print("  gain margin, upper  none (no gain above 1 destabilises the loop)\n");
  }
  if (std::isfinite(m.phase_margin_deg)) {
    fmt::print("  phase margin        {:>8.4g} deg (at {:.4g} rad/s)\n", m.phase_margin_deg,
               m.phase_margin_at_rad_s);
    fmt::print(
        "  delay margin        {:>8.4g} ms  (at {:.4g} rad/s); the firmware acts {:.2g} ms "
        "after it samples: {:.0f}x that\n",
        m.delay_margin_s * 1e3, m.delay_margin_at_rad_s, kFirmwareSampleToActuation_s * 1e3,
        m.delay_margin_s / kFirmwareSampleToActuation_s);
  } else {
    fmt::print("  phase and delay margin: none (|L| never crosses 1)\n");
  }
}

// Where J turns: the wheel's own part and the drive's (core/robot.hpp).
std::string wheel_inertia_source(const RobotParams& robot, const InertiaSplit& split) {
  if (split.wheel_from_file) return "wheel.inertia_kgm2";
  return robot.mechanics == BalanceMechanics::kPaper ? "the whole of J (the paper's model)"
                                                     : "a uniform disc, m r^2 / 2";
}

void print_human(const BalanceDesign& d, const RobotParams& robot, const std::string& sources) {
  fmt::print("Balancing model from {}\n", sources);
  const InertiaSplit split = inertia_split(robot);
  fmt::print(
      "mechanics: {} (--model): of J = {:.6g} kg m^2, J_w = {:.6g} turns with the wheel ({}) "
      "and J_d = {:.6g} with the drive, relative to the body\n",
      to_string(robot.mechanics), robot.motor_inertia_kgm2, split.wheel_kgm2,
      wheel_inertia_source(robot, split), split.drive_kgm2);
  fmt::print("state [x_m, theta_rad, x_dot_m_s, theta_dot_rad_s], input v [V] on both motors\n\n");
  auto matrix = [](const char* name, const Eigen::MatrixXd& M) {
    fmt::print("{} =\n", name);
    for (Eigen::Index i = 0; i < M.rows(); ++i) {
      fmt::print("  ");
      for (Eigen::Index j = 0; j < M.cols(); ++j) fmt::print(" {:>13.6g}", M(i, j));
      fmt::print("\n");
    }
  };
  matrix("A (continuous, eq. 20)", d.continuous.A);
  matrix("B (continuous, eq. 20)", d.continuous.B);
  matrix(fmt::format("Ad (zero-order hold, Ts = {} s)", d.ts_s).c_str(), d.Ad);
  matrix("Bd", d.Bd);
  fmt::print("\ncontrollability: rank {} of 4, condition number {:.3g}\n", d.controllability.rank,
             d.controllability.condition_number);
  fmt::print(
      "LQR: Q = diag({}, {}, {}, {}), R = {}; DARE solved in {} doubling steps, "
      "relative residual {:.2g}\n\n",
      d.weights.q(0), d.weights.q(1), d.weights.q(2), d.weights.q(3), d.weights.r,
      d.dare_iterations, d.dare_relative_residual);
  fmt::print("gains (v = -K x + Nbar x_ref):\n");
  fmt::print("  K_x          {:>12.6g} V/m\n", d.K(0));
  fmt::print("  K_theta      {:>12.6g} V/rad\n", d.K(1));
  fmt::print("  K_x_dot      {:>12.6g} V s/m\n", d.K(2));
  fmt::print("  K_theta_dot  {:>12.6g} V s/rad\n", d.K(3));
  fmt::print("  Nbar         {:>12.6g} V/m\n", d.Nbar);
  if (d.integral) {
    fmt::print(
        "  K_integral   {:>12.6g} V/(m s)  (on xi, the integral of x - x_ref; q_integral {})\n",
        d.K_integral, d.weights.q_integral);
  }
  if (d.weights.latency_s > 0) {
    fmt::print(
        "  K_u_prev     {:>12.6g} V/V  (on the previous command; designed for {:.3g} ms "
        "from sample to motors)\n",
        d.K_u, d.weights.latency_s * 1e3);
  }
  fmt::print("\n");
  fmt::print("{:<28} {:>8} {:>9} {:>12} {:>10}\n", "closed-loop pole z", "|z|", "damping",
             "w_n [rad/s]", "tau [s]");
  for (const auto& z : d.closed_loop_poles) {
    PoleInfo p = describe_discrete_pole(z, d.ts_s);
    fmt::print("{:<28} {:>8.4f} {:>9.3f} {:>12.4g} {:>10.4g}\n",
               fmt::format("{:.6f} {:+.6f}i", z.real(), z.imag()), p.magnitude, p.damping_ratio,
               p.natural_freq_rad_s, p.time_constant_s);
  }
  fmt::print("open-loop poles z:");
  for (const auto& z : d.open_loop_poles) fmt::print(" {:.6g}{:+.6g}i", z.real(), z.imag());
  fmt::print("\n");
}

int run(const GainsOptions& o) {
  if (!o.scenario.empty() && o.robustness.samples == 0 && !o.perturb.nonlinear_margins) {
    throw UsageError("--scenario: only --robustness and --nonlinear-margins run a scenario");
  }
  const LqrWeights weights = lqr_weights(o.lqr);
  ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  RobotParams robot = robot_params(params);
  apply_model(o.lqr, robot);
  BalanceDesign d;
  try {
    d = design_balance_controller(robot, o.lqr.ts_s, weights);
  } catch (const Error& e) {
    throw e.within(params.files());
  }
  // The same gains on the drive-on-body mechanics (docs/theory.md, "Where the
  // drive's inertia turns"), when the design was made in the paper's: the
  // margins a robot whose motor housings tilt with its body would have.
  std::optional<LoopMargins> physical;
  if (robot.mechanics == BalanceMechanics::kPaper) {
    RobotParams other = robot;
    other.mechanics = BalanceMechanics::kDriveOnBody;
    const BalanceDesign od = design_balance_controller(other, o.lqr.ts_s, weights);
    physical = loop_margins(od.A_loop, od.B_loop, d.K_loop, d.ts_s);
  }
  // The header names the files without their folders, so that it does not
  // depend on where the command ran.
  std::string names;
  for (const std::string& path : o.params) {
    if (!names.empty()) names += ", ";
    names += path.substr(path.find_last_of('/') + 1);
  }
  // The attitude filter's constants: [kalman] when present, the paper's otherwise.
  const KalmanTuning kalman = kalman_tuning(params);
  if (kalman.r_angle_rad2 < kBalancingMinRAngle_rad2) {
    fmt::print(stderr,
               "warning: {}: kalman.r_angle_rad2 = {:.3g} rad^2 is below {} rad^2: the filter "
               "trusts the accelerometer, which takes the wheels' acceleration for tilt, and the "
               "simulated robot falls with 0.01 (docs/kalman.md); the header gets it as given\n",
               params.where("kalman.r_angle_rad2"), kalman.r_angle_rad2, kBalancingMinRAngle_rad2);
  }
  // The drive's inverse: [drive_model] when present, the ideal drive's otherwise.
  const HeaderDrive drive = workflow::header_drive(params);
  std::vector<std::string> sensor_warnings;
  const HeaderSensors sensors = workflow::header_sensors(params, sensor_warnings);
  print_warnings(sensor_warnings);
  std::string header = gains_header(robot, d, names, kalman, drive, sensors);
  const std::string hash = gains_input_hash(robot, d.ts_s, d.weights, kalman, drive, sensors);

  // A design for the delay has it inside its loop: its margin is on top of it.
  if (d.margins.delay_margin_s + d.weights.latency_s < kFirmwareSampleToActuation_s) {
    fmt::print(stderr,
               "warning: {}: the delay margin, {:.3g} ms, is below the {:.2g} ms the firmware "
               "takes from sampling to driving the motors: the robot will oscillate or fall with "
               "these gains\n",
               params.files(), d.margins.delay_margin_s * 1e3, kFirmwareSampleToActuation_s * 1e3);
  }
  if (!o.check.empty()) {
    std::string existing = read_file(o.check);
    std::string why = gains_header_staleness(existing, header);
    if (!why.empty()) throw Error(fmt::format("{}: stale gains header: {}", o.check, why));
    fmt::print(stderr, "{}: up to date\n", o.check);
    return 0;
  }
  // Before anything is written: the gains on plants drawn within the files'
  // error bars and tolerances (the files are the plant: the robot the gains
  // are for).
  std::optional<RobustnessRun> robust;
  PerturbationRuns perturbed;
  if (o.robustness.samples > 0 || o.perturb.firmware_step || o.perturb.nonlinear_margins ||
      o.perturb.imu != "analog") {
    const Scenario scenario = scenario_option(o.scenario);
    workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(params, params);
    setup.design_robot = robot;
    perturbed = run_perturbations(o.perturb, d, setup, params, scenario);
    warn_perturbation_runs(perturbed, params.files());
  }
  if (o.robustness.samples > 0) {
    const Scenario scenario = scenario_option(o.scenario);
    workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(params, params);
    setup.design_robot = robot;
    if (o.perturb.firmware_step) {
      workflow::use_firmware_step(setup, d, params, o.perturb.imu == "mpu6050");
    }
    robust = run_robustness(o.robustness, d, setup, params, scenario);
    const workflow::RobustnessResult& r = robust->result;
    if (r.stayed_up < r.samples.size()) {
      const workflow::RobustnessSample& w = r.samples[r.worst];
      fmt::print(stderr,
                 "warning: {}: {} of {} plants drawn within the files' error bars and tolerances "
                 "fall under these gains through {} (the first at {:.3f} s)\n",
                 params.files(), r.samples.size() - r.stayed_up, r.samples.size(),
                 o.scenario.empty() ? std::string("the paper's section 10 scenario") : o.scenario,
                 w.fall_time_s);
    }
  }

  if (!o.plot.empty()) write_plot(figures::gains(d, names), o.plot);
  if (!o.output.empty()) write_file_atomically(o.output, header);
  std::string uploaded_to;
  if (o.upload) {
    SerialPort port(o.port, o.baud);
    const GainsUploadResult up = upload_gains(port, firmware_gains(d, kalman, hash));
    uploaded_to = up.firmware;
    fmt::print(stderr,
               "{}: {} stored the gains (input hash {}); they take effect at its next boot\n",
               o.port, up.firmware, hash.substr(0, 8));
  }

  if (o.json) {
    nlohmann::json j;
    j["ts_s"] = d.ts_s;
    const InertiaSplit split = inertia_split(robot);
    j["mechanics"] = {{"model", to_string(robot.mechanics)},
                      {"wheel_inertia_kgm2", split.wheel_kgm2},
                      {"drive_inertia_kgm2", split.drive_kgm2},
                      {"wheel_inertia_from", wheel_inertia_source(robot, split)}};
    j["A"] = matrix_json(d.continuous.A);
    j["B"] = vector_json(d.continuous.B);
    j["Ad"] = matrix_json(d.Ad);
    j["Bd"] = vector_json(d.Bd);
    j["controllability_rank"] = d.controllability.rank;
    j["controllability_condition_number"] = d.controllability.condition_number;
    j["q"] = o.lqr.q;
    j["r"] = o.lqr.r;
    j["K"] = vector_json(d.K.transpose());
    j["Nbar"] = d.Nbar;
    j["lqi"] = d.integral;
    j["q_integral"] = d.weights.q_integral;
    j["K_integral_V_per_m_s"] = d.K_integral;
    j["latency_s"] = d.weights.latency_s;
    j["K_u_prev_V_per_V"] = d.K_u;
    j["closed_loop_poles"] = poles_json(d.closed_loop_poles);
    j["open_loop_poles"] = poles_json(d.open_loop_poles);
    j["margins"] = margins_json(d.margins);
    if (physical) j["margins_drive_on_body"] = margins_json(*physical);
    j["dare_iterations"] = d.dare_iterations;
    j["dare_relative_residual"] = d.dare_relative_residual;
    j["input_hash"] = hash;
    j["sensors"] = {{"encoder_cpr", sensors.encoder_cpr},
                    {"encoder_cpr_from_files", sensors.encoder_cpr_from_files},
                    {"accel_sensitivity_V_per_g", sensors.accel_sensitivity_V_per_g},
                    {"accel_zero_V", sensors.accel_zero_V},
                    {"gyro_sensitivity_V_per_deg_s", sensors.gyro_sensitivity_V_per_deg_s},
                    {"gyro_null_V", sensors.gyro_null_V},
                    {"motor_left_polarity", sensors.motor_polarity[0]},
                    {"motor_right_polarity", sensors.motor_polarity[1]},
                    {"defaulted", sensors.defaulted}};
    auto law = [](const DriveInverseDirection& l) {
      return nlohmann::json{{"offset_duty", l.offset_duty}, {"duty_per_volt", l.duty_per_volt}};
    };
    auto wheel = [&](std::size_t w) {
      return nlohmann::json{{"forward", law(drive.wheel_inverse[w].forward)},
                            {"backward", law(drive.wheel_inverse[w].backward)},
                            {"gain_scale", drive.gain_scale[w]}};
    };
    j["drive_inverse"] = {{"structure", drive.structure},
                          {"from_drive_model", drive.from_files},
                          {"driver_drop_V", drive.drive.driver_drop_V},
                          {"diode_drop_V", drive.drive.diode_drop_V},
                          {"inductance_H", drive.drive.inductance_H},
                          {"driver_drop_asymmetry_V", drive.drive.drop_asymmetry_V},
                          {"threshold_V", drive.inverse.threshold_V},
                          {"exact_at_rest_only", drive.inverse.exact_at_rest_only},
                          {"per_wheel", drive.per_wheel},
                          {"left", wheel(0)},
                          {"right", wheel(1)}};
    j["kalman"] = {{"q_angle_rad2_per_s", kalman.q_angle_rad2_per_s},
                   {"q_gyro_rad2_per_s3", kalman.q_gyro_rad2_per_s3},
                   {"r_angle_rad2", kalman.r_angle_rad2}};
    if (!o.output.empty()) j["header"] = o.output;
    if (o.upload) j["uploaded"] = {{"port", o.port}, {"firmware", uploaded_to}};
    if (robust) j["robustness"] = robustness_json(*robust);
    add_perturbation_json(perturbed, j);
    print_json(j);
  } else {
    print_human(d, robot, params.files());
    print_margins(d.margins, std::string(d.integral ? "; with the integrator" : "") +
                                 (d.K_loop.size() > 4 + (d.integral ? 1 : 0)
                                      ? "; with the held input of the delay"
                                      : ""));
    if (physical) {
      const bool thin = !(physical->phase_margin_deg >= 30) || !(physical->delay_margin_s >= 0.03);
      fmt::print(
          "  on the drive-on-body mechanics (the rotor and gears turning with the body, "
          "--model drive-on-body): phase margin {:.4g} deg, delay margin {:.4g} ms, gain margin "
          "{:.4g} to {:.4g} x{}\n",
          physical->phase_margin_deg, physical->delay_margin_s * 1e3, physical->gain_margin_lower,
          physical->gain_margin_upper,
          thin ? ": THIN, below 30 deg or 30 ms (docs/balancing.md)" : "");
    }
    fmt::print(
        "\ndrive inverse ({}): duty = sign(v) (offset + |v| gain) for |v| > {:.4g} V\n"
        "  forward   offset {:.6g}, gain {:.6g} 1/V\n  backward  offset {:.6g}, gain {:.6g} "
        "1/V\n",
        drive.from_files ? "structure " + drive.structure + " from [drive_model]"
                         : std::string("no [drive_model]: the ideal drive"),
        drive.inverse.threshold_V, drive.inverse.forward.offset_duty,
        drive.inverse.forward.duty_per_volt, drive.inverse.backward.offset_duty,
        drive.inverse.backward.duty_per_volt);
    if (drive.per_wheel) {
      for (std::size_t w = 0; w < 2; ++w) {
        const DriveInverse& inv = drive.wheel_inverse[w];
        fmt::print(
            "  {:<5}     forward offset {:.6g}, gain {:.6g} 1/V; backward offset {:.6g}, gain "
            "{:.6g} 1/V (its own drive's law)\n",
            w == 0 ? "left" : "right", inv.forward.offset_duty, inv.forward.duty_per_volt,
            inv.backward.offset_duty, inv.backward.duty_per_volt);
      }
      // What the scale is: each wheel's law times (K/R of [motor]) / (its own
      // K/R), so that it gives the design model's torque per volt; it is not
      // the left wheel against the right, which the difference below is.
      const double left = drive.wheel_inverse[0].forward.duty_per_volt;
      const double right = drive.wheel_inverse[1].forward.duty_per_volt;
      fmt::print(
          "  the wheels' forward gains differ by {:.2g} % (right against left); each is its own "
          "drive's gain scaled to the design model's torque per volt (K/R of [motor]): left x "
          "{:.5g}, right x {:.5g}\n",
          100 * (right / left - 1), drive.gain_scale[0], drive.gain_scale[1]);
    }
    if (robust) print_robustness(*robust);
    print_perturbation_runs(perturbed);
  }
  if (!o.output.empty()) announce_written(o.output);
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<GainsOptions>();
  CLI::App* sub = root.add_subcommand(
      "gains",
      "Build the balancing model (eqs. 18-20), design the discrete LQR and write the "
      "balancing firmware's gains header");
  reads_files(
      sub->add_option("params", opts->params,
                      "Parameter files (TOML); a key in a later file overrides an earlier one")
          ->required());
  add_lqr_options(*sub, opts->lqr);
  writes_file(
      sub->add_option("-o,--output", opts->output,
                      "Write the firmware gains header to this file (written whole or not at all)"),
      output_kinds::gains_header());
  reads_files(sub->add_option("--check", opts->check,
                              "Exit 1 when this existing header is stale for the given parameters")
                  ->excludes("--output"));
  add_plot_option(sub, opts->plot, "the closed- and open-loop poles in the z-plane");
  auto* upload = sub->add_flag(
      "--upload", opts->upload,
      "Send the gains to the balancing firmware on --port: it stores them in EEPROM (checked "
      "by a CRC) and uses them from its next boot");
  auto* port = sub->add_option("--port", opts->port, "Serial port of the balancing firmware");
  sub->add_option("--baud", opts->baud, "Baud rate for --upload (default 250000, the firmware's)")
      ->check(CLI::PositiveNumber)
      ->check(plausible("capture.baud"));
  upload->needs(port);
  port->needs(upload);
  upload->excludes("--check");
  add_robustness_options(*sub, opts->robustness, "the paper's section 10 scenario (or --scenario)");
  add_perturbation_options(*sub, opts->perturb, false);
  reads_files(sub->add_option("--scenario", opts->scenario,
                              "Scenario file (TOML) the --robustness samples and "
                              "--nonlinear-margins run through"));
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(50, setup);

}  // namespace gains_cmd
}  // namespace boram::cli
