// boram kalman LOG : replays an IMU log through the firmware's attitude filter
// (the paper's section 5.3), measures the gyro bias and both sensors' noise on
// the stillest stretch, and suggests Q and R (docs/kalman.md).
#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "cli/plot_option.hpp"
#include "cli/ranges.hpp"
#include "core/constants.hpp"
#include "core/error.hpp"
#include "core/imu_kalman.hpp"
#include "formats/atomic_file.hpp"
#include "formats/identified_params.hpp"
#include "formats/kalman_params.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "present/figures.hpp"
#include "workflow/imu_scale.hpp"

namespace boram::cli {
namespace kalman_cmd {

constexpr double kDegPerRad = 180 / kPi;
// A stretch whose gyro wanders more than this (6 deg/s RMS, ten times the
// ADXRS300's own noise over its 40 Hz band) was not still: its "bias" and
// "noise" would be motion, so nothing is written from it.
constexpr double kStillGyroLimit_rad_s = 0.1;

struct KalmanOptions {
  std::string log;
  std::vector<std::string> params;
  std::optional<double> q_angle, q_gyro, r_angle;
  double still_s = 2.0;
  double bias_time_s = 10.0;
  double zero_counts = 512;
  CLI::Option* zero_counts_flag = nullptr;
  std::string output;
  std::string plot;
  std::string write_params;
  bool json = false;
};

constexpr std::string_view kTraceHeader =
    "t_s,accel_angle_rad,gyro_rate_rad_s,gyro_angle_rad,kalman_angle_rad,kalman_bias_rad_s,"
    "kalman_rate_rad_s,still";

std::string trace_csv(const ImuAnalysis& a) {
  const ImuTrace& t = a.trace;
  std::string out = std::string(kTraceHeader) + "\n";
  for (std::size_t i = 0; i < a.samples; ++i) {
    const bool still = i >= a.still.first && i < a.still.first + a.still.count;
    out += fmt::format("{:.6f},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{}\n", t.t_s[i],
                       t.accel_angle_rad[i], t.gyro_rate_rad_s[i], t.gyro_angle_rad[i],
                       t.kalman_angle_rad[i], t.kalman_bias_rad_s[i], t.kalman_rate_rad_s[i],
                       still ? 1 : 0);
  }
  return out;
}

nlohmann::json tuning_json(const KalmanTuning& t) {
  return {{"q_angle_rad2_per_s", t.q_angle_rad2_per_s},
          {"q_gyro_rad2_per_s3", t.q_gyro_rad2_per_s3},
          {"r_angle_rad2", t.r_angle_rad2}};
}

nlohmann::json steady_json(const KalmanSteadyState& s) {
  return {{"K_angle", s.K(0)},
          {"K_bias", s.K(1)},
          {"angle_stddev_rad", std::sqrt(s.P_posterior(0, 0))},
          {"bias_stddev_rad_s", std::sqrt(s.P_posterior(1, 1))},
          {"time_constants_s", {s.time_constants_s[0], s.time_constants_s[1]}}};
}

// The reasoning behind each suggested value, one line each.
std::vector<std::string> reasoning(const ImuAnalysis& a, const ImuAnalysisOptions& o) {
  const KalmanSuggestion& s = a.suggestion;
  const StillStretch& st = a.still;
  std::vector<std::string> lines;
  lines.push_back(fmt::format(
      "Q_angle = sigma_gyro^2 * dt = {:.4g}^2 * {:.4g} = {:.3g} rad^2/s: white gyro noise of "
      "sigma per sample, integrated over one period, is an angle random walk of that density{}",
      s.gyro_noise_used_rad_s, a.sample_period_s, s.tuning.q_angle_rad2_per_s,
      s.gyro_noise_floored
          ? fmt::format(" (the measured {:.3g} rad/s is below one count / sqrt 12 = {:.3g} rad/s: "
                        "the quantisation floor is used)",
                        st.gyro_noise_rad_s, s.gyro_quantisation_rad_s)
          : ""));
  lines.push_back(fmt::format(
      "R_angle = max(rest noise^2 {:.3g}, motion error^2 {:.3g}) = {:.3g} rad^2: at rest the "
      "accelerometer angle scatters by {:.3g} rad{}; over the whole log it departs from the "
      "de-biased gyro angle by {:.3g} rad RMS (lateral acceleration), and the filter must not "
      "trust it more than that",
      s.r_still_rad2, s.r_motion_rad2, s.tuning.r_angle_rad2, s.accel_noise_used_rad,
      s.accel_noise_floored ? " (quantisation floor, one count / sqrt 12)" : "",
      std::sqrt(s.r_motion_rad2)));
  std::string drift =
      s.bias_drift_resolved
          ? fmt::format(
                "the bias moved {:.3g} rad/s between the stretch's halves (noise alone: "
                "{:.2g}), a random walk of {:.3g} rad^2/s^3",
                st.gyro_bias_change_rad_s, st.gyro_bias_change_stddev_rad_s, s.q_gyro_from_drift)
          : fmt::format(
                "the bias did not move measurably within the stretch ({:.2g} +- {:.2g} "
                "rad/s between its halves)",
                st.gyro_bias_change_rad_s, st.gyro_bias_change_stddev_rad_s);
  lines.push_back(fmt::format(
      "Q_gyro = {:.3g} rad^2/s^3: {}; at least {:.3g} so that the filter follows a bias change "
      "(temperature) with a time constant of {:g} s",
      s.tuning.q_gyro_rad2_per_s3, drift, s.q_gyro_from_time_constant, o.bias_time_constant_s));
  return lines;
}

void print_human(std::FILE* to, const ImuAnalysis& a, const std::string& log,
                 const std::string& tuning_source, const std::vector<std::string>& why) {
  auto deg = [](double rad) { return rad * kDegPerRad; };
  const StillStretch& st = a.still;
  const ImuSummary& s = a.summary;
  fmt::print(to, "IMU log {}: {} samples every {:.6g} s ({:.4g} Hz), {:.4g} s{}\n", log, a.samples,
             a.sample_period_s, 1 / a.sample_period_s, a.duration_s,
             a.gaps ? fmt::format(", {} gaps (lost frames)", a.gaps) : "");
  fmt::print(to,
             "\nReplayed filter ({}): Q_angle {:.4g} rad^2/s, Q_gyro {:.4g} rad^2/s^3, "
             "R_angle {:.4g} rad^2\n",
             tuning_source, a.tuning.q_angle_rad2_per_s, a.tuning.q_gyro_rad2_per_s3,
             a.tuning.r_angle_rad2);
  auto steady = [&](const KalmanSteadyState& ss) {
    fmt::print(to,
               "  steady state: gains K_angle {:.4g}, K_bias {:.4g} rad/s per rad; angle sigma "
               "{:.3g} rad, bias sigma {:.3g} rad/s; error time constants {:.3g} s, {:.3g} s\n",
               ss.K(0), ss.K(1), std::sqrt(ss.P_posterior(0, 0)), std::sqrt(ss.P_posterior(1, 1)),
               ss.time_constants_s[0], ss.time_constants_s[1]);
  };
  steady(a.steady);
  fmt::print(to,
             "  at the end: angle {:.4g} rad ({:.3g} deg), accelerometer {:.4g} rad, "
             "integrated gyro {:.4g} rad (drift {:+.3g} rad); bias {:.4g} rad/s\n",
             s.final_kalman_angle_rad, deg(s.final_kalman_angle_rad), s.final_accel_angle_rad,
             s.final_gyro_angle_rad, s.gyro_drift_rad, s.final_bias_rad_s);
  fmt::print(to,
             "  filter minus accelerometer: {:.3g} rad RMS; largest accelerometer angle "
             "{:.3g} rad\n",
             s.rms_kalman_minus_accel_rad, s.max_abs_accel_angle_rad);
  fmt::print(to, "\nStillest stretch: {:.4g} s to {:.4g} s ({} samples)\n", st.t_start_s,
             st.t_end_s, st.count);
  fmt::print(to, "  gyro bias   {:+.4g} rad/s ({:+.3g} deg/s) +- {:.2g}\n", st.gyro_bias_rad_s,
             deg(st.gyro_bias_rad_s), st.gyro_bias_stddev_rad_s);
  fmt::print(to, "  gyro noise  {:.4g} rad/s ({:.3g} deg/s) per sample\n", st.gyro_noise_rad_s,
             deg(st.gyro_noise_rad_s));
  fmt::print(to,
             "  accel angle {:+.4g} rad ({:+.3g} deg) at rest, noise {:.4g} rad per sample "
             "(x {:.3g} g, y {:.3g} g)\n",
             st.accel_angle_mean_rad, deg(st.accel_angle_mean_rad), st.accel_angle_noise_rad,
             st.accel_x_noise_g, st.accel_y_noise_g);
  fmt::print(to, "\nSuggested tuning:\n");
  for (const std::string& line : why) fmt::print(to, "  - {}\n", line);
  steady(a.suggested_steady);
}

int run(const KalmanOptions& o) {
  // The replayed tuning: the paper's, then [kalman] of --params, then flags.
  KalmanTuning tuning;
  std::string source = "the paper's section 5.3";
  if (!o.params.empty()) {
    ParamSet params = ParamSet::load(o.params);
    print_warnings(params.warnings());
    if (has_kalman_tuning(params)) source = params.files();
    tuning = kalman_tuning(params);
  }
  auto flag = [&](const std::optional<double>& v, double& into, const char* name) {
    if (!v) return;
    if (!(std::isfinite(*v) && *v > 0)) {
      throw Error(fmt::format("{} = {}: must be positive", name, *v));
    }
    into = *v;
    source = "flags";
  };
  flag(o.q_angle, tuning.q_angle_rad2_per_s, "--q-angle");
  flag(o.q_gyro, tuning.q_gyro_rad2_per_s3, "--q-gyro");
  flag(o.r_angle, tuning.r_angle_rad2, "--r-angle");

  Log log = read_input_log(o.log);
  if (log.accel_x.empty() || log.accel_y.empty() || log.gyro.empty()) {
    throw Error(fmt::format("{}: an IMU log needs the columns accel_x, accel_y and gyro", o.log));
  }
  ImuSamples samples{log.t_s, log.accel_x, log.accel_y, log.gyro};
  ImuAnalysisOptions options;
  options.sensor = workflow::imu_scale(log);
  options.still_window_s = o.still_s;
  options.bias_time_constant_s = o.bias_time_s;
  options.zero_counts = o.zero_counts;
  if (options.sensor.mpu6050 && o.zero_counts_flag != nullptr && o.zero_counts_flag->count() > 0) {
    // The MPU-6050's readings are signed, zero at 0: there is no ADC zero.
    print_warnings({fmt::format(
        "{}: --zero-counts {} is ignored: the log's IMU is an MPU-6050 (imu = mpu6050), whose "
        "readings are signed and zero at 0 counts; it applies to the analog sensors on the ADC",
        o.log, o.zero_counts)});
  }
  ImuAnalysis a;
  try {
    a = analyze_imu(samples, tuning, options);
  } catch (const Error& e) {
    throw e.within(o.log);
  }
  const std::vector<std::string> why = reasoning(a, options);
  std::vector<std::string> warnings;
  if (a.still.t_end_s - a.still.t_start_s < 0.9 * o.still_s) {
    warnings.push_back(
        fmt::format("{}: the log is shorter than the {} s still window", o.log, o.still_s));
  }
  const bool still = a.still.gyro_noise_rad_s <= kStillGyroLimit_rad_s;
  if (!still) {
    warnings.push_back(fmt::format(
        "{}: the stillest {} s still move (gyro {:.3g} rad/s RMS, more than {} rad/s): the "
        "bias and noise are not those of a still sensor",
        o.log, o.still_s, a.still.gyro_noise_rad_s, kStillGyroLimit_rad_s));
  }
  // docs/kalman.md, "A still log's R_angle".
  const bool unsafe_r = a.suggestion.tuning.r_angle_rad2 < kBalancingMinRAngle_rad2;
  if (unsafe_r) {
    warnings.push_back(fmt::format(
        "{}: the suggested R_angle {:.3g} rad^2 is below {} rad^2: measured without the motion "
        "of balancing, it trusts the accelerometer, which takes the wheels' acceleration for "
        "tilt (the simulated robot falls with 0.01); for the firmware use a log taken while "
        "balancing, or keep the paper's 0.3 (docs/kalman.md){}",
        o.log, a.suggestion.tuning.r_angle_rad2, kBalancingMinRAngle_rad2,
        o.write_params.empty()
            ? std::string()
            : fmt::format("; {} gets no kalman.r_angle_rad2 (the suggestion is kept as "
                          "provenance.kalman.suggested_r_angle_rad2)",
                          o.write_params)));
  }
  // Printed once the outputs are written: a failure is one error line.
  if (!o.output.empty()) write_file_atomically(o.output, trace_csv(a));
  if (!o.plot.empty()) {
    write_plot(figures::kalman(a, figures::file_names({o.log})), o.plot);
  }
  if (!o.write_params.empty()) {
    if (!still) {
      throw Error(fmt::format("{}: not written: {} has no still stretch to measure from",
                              o.write_params, o.log));
    }
    const KalmanTuning& t = a.suggestion.tuning;
    IdentifiedUpdate update;
    update.values = {{"kalman.q_angle_rad2_per_s", t.q_angle_rad2_per_s},
                     {"kalman.q_gyro_rad2_per_s3", t.q_gyro_rad2_per_s3},
                     {"kalman.gyro_bias_rad_s", a.still.gyro_bias_rad_s},
                     {"kalman.gyro_noise_rad_s", a.still.gyro_noise_rad_s},
                     {"kalman.accel_angle_noise_rad", a.still.accel_angle_noise_rad}};
    // An R_angle the balancing loop falls with is not written where gains
    // would take it.
    if (!unsafe_r) update.values.push_back({"kalman.r_angle_rad2", t.r_angle_rad2});
    update.provenance_name = "kalman";
    update.provenance = {{"log", o.log.substr(o.log.find_last_of('/') + 1)},
                         {"still_start_s", a.still.t_start_s},
                         {"still_end_s", a.still.t_end_s},
                         {"method", "boram kalman: still-stretch noise (docs/kalman.md)"}};
    if (unsafe_r) update.provenance.push_back({"suggested_r_angle_rad2", t.r_angle_rad2});
    write_identified_params(o.write_params, update);
  }
  print_warnings(warnings);

  if (o.json) {
    const StillStretch& st = a.still;
    const ImuSummary& s = a.summary;
    nlohmann::json j;
    j["log"] = o.log;
    j["samples"] = a.samples;
    j["sample_period_s"] = a.sample_period_s;
    j["duration_s"] = a.duration_s;
    j["gaps"] = a.gaps;
    j["tuning"] = tuning_json(a.tuning);
    j["steady_state"] = steady_json(a.steady);
    j["still"] = {{"t_start_s", st.t_start_s},
                  {"t_end_s", st.t_end_s},
                  {"samples", st.count},
                  {"is_still", still},
                  {"gyro_bias_rad_s", st.gyro_bias_rad_s},
                  {"gyro_bias_stddev_rad_s", st.gyro_bias_stddev_rad_s},
                  {"gyro_noise_rad_s", st.gyro_noise_rad_s},
                  {"accel_angle_mean_rad", st.accel_angle_mean_rad},
                  {"accel_angle_noise_rad", st.accel_angle_noise_rad},
                  {"accel_x_noise_g", st.accel_x_noise_g},
                  {"accel_y_noise_g", st.accel_y_noise_g},
                  {"gyro_bias_change_rad_s", st.gyro_bias_change_rad_s},
                  {"gyro_bias_change_stddev_rad_s", st.gyro_bias_change_stddev_rad_s}};
    nlohmann::json sug = tuning_json(a.suggestion.tuning);
    sug["r_still_rad2"] = a.suggestion.r_still_rad2;
    sug["r_motion_rad2"] = a.suggestion.r_motion_rad2;
    sug["q_gyro_from_drift"] = a.suggestion.q_gyro_from_drift;
    sug["q_gyro_from_time_constant"] = a.suggestion.q_gyro_from_time_constant;
    sug["steady_state"] = steady_json(a.suggested_steady);
    sug["reasoning"] = why;
    j["suggested"] = sug;
    j["summary"] = {{"final_kalman_angle_rad", s.final_kalman_angle_rad},
                    {"final_accel_angle_rad", s.final_accel_angle_rad},
                    {"final_gyro_angle_rad", s.final_gyro_angle_rad},
                    {"final_bias_rad_s", s.final_bias_rad_s},
                    {"gyro_drift_rad", s.gyro_drift_rad},
                    {"rms_kalman_minus_accel_rad", s.rms_kalman_minus_accel_rad},
                    {"max_abs_accel_angle_rad", s.max_abs_accel_angle_rad}};
    if (!o.output.empty()) j["trace"] = o.output;
    if (!o.write_params.empty()) j["params"] = o.write_params;
    print_json(j);
  } else {
    print_human(stdout, a, o.log, source, why);
  }
  if (!o.output.empty()) announce_written(o.output);
  if (!o.write_params.empty()) announce_written(o.write_params, "the suggested [kalman]");
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<KalmanOptions>();
  CLI::App* sub = root.add_subcommand(
      "kalman",
      "Replay an IMU log through the firmware's Kalman filter (paper section 5.3), measure the "
      "gyro bias and the sensors' noise on its stillest stretch, and suggest Q and R");
  reads_files(sub->add_option("log", opts->log, "IMU log (CSV with accel_x, accel_y, gyro columns)")
                  ->required());
  reads_files(sub->add_option(
      "--params", opts->params,
      "Parameter files whose [kalman] keys set the replayed tuning (flags override)"));
  sub->add_option("--q-angle", opts->q_angle,
                  "Angle process noise density Q_angle, in rad^2/s (default 0.001, the paper's)")
      ->check(plausible("kalman.q_angle_rad2_per_s"));
  sub->add_option("--q-gyro", opts->q_gyro,
                  "Gyro-bias process noise density Q_gyro, in rad^2/s^3 (default 0.003)")
      ->check(plausible("kalman.q_gyro_rad2_per_s3"));
  sub->add_option("--r-angle", opts->r_angle,
                  "Accelerometer-angle variance R_angle, in rad^2 (default 0.3)")
      ->check(plausible("kalman.r_angle_rad2"));
  sub->add_option("--still-s", opts->still_s, "Length of the still stretch to find, in seconds")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--bias-time-s", opts->bias_time_s,
                  "Slowest bias-tracking time constant the suggested Q_gyro allows, in seconds")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  opts->zero_counts_flag =
      sub->add_option("--zero-counts", opts->zero_counts,
                      "ADC counts of the sensors' 2.5 V zero (the A0 reference), in counts")
          ->capture_default_str()
          ->check(plausible("imu.zero_counts"));
  add_plot_option(sub, opts->plot,
                  "the accelerometer, integrated-gyro and filter angles and the bias estimate "
                  "against time (the paper's Figures 4 and 5)");
  writes_file(
      sub->add_option("-o,--output", opts->output,
                      "Write the trace (accelerometer angle, integrated gyro, filter) as CSV"),
      output_kinds::csv("a trace CSV written by boram kalman", std::string(kTraceHeader)));
  writes_file(
      sub->add_option("--write-params", opts->write_params,
                      "Write the suggested tuning into this identified-values parameter file "
                      "([kalman] keys; an existing file is updated)"),
      output_kinds::identified_params());
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(45, setup);

}  // namespace kalman_cmd
}  // namespace boram::cli
