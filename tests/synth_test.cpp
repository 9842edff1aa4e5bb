// Synthetic experiments (src/core/synth.hpp), experiment files
// (src/formats/experiment.hpp) and `boram synth` end to end.
#include "core/synth.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "allow_unknown_keys.hpp"
#include "cli_runner.hpp"
#include "core/error.hpp"
#include "core/torque_speed_synth.hpp"
#include "formats/experiment.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"

namespace boram {
namespace synth_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";

RobotParams paper() { return robot_params(ParamSet::load({source_path(kPaperRobot)})); }

ExperimentSpec spec_of(const std::string& file) {
  return read_experiment(source_path("experiments/" + file)).spec;
}

std::string error_of(const std::string& text) {
  try {
    parse_experiment(text, "e.toml");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

const std::string kTorqueSpeed =
    "format = \"boram-experiment/1\"\nexperiment = \"torque-speed\"\nsample_rate_hz = 500\n"
    "duration_s = 28\npwm_hz = 31370\nduties = [0.333, 0.556, 0.778, 1.0]\nstep_s = 3.0\n"
    "rest_s = 4.0\n";

std::string with(const std::string& from, const std::string& to) {
  std::string t = kTorqueSpeed;
  auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return t.replace(at, from.size(), to);
}

TEST(Experiment, ReadsTheBundledFiles) {
  const ExperimentSpec d = spec_of("drop-weight.toml");
  EXPECT_EQ(d.experiment, "drop-weight");
  EXPECT_EQ(d.load_mass_kg, 0.059);
  EXPECT_EQ(d.pulley_radius_m, 0.0293);
  const ExperimentSpec t = spec_of("torque-speed-3921.toml");
  EXPECT_EQ(t.pwm_hz, 3921);
  EXPECT_EQ(t.duties, (std::vector<double>{0.333, 0.556, 0.778, 1.0}));
  EXPECT_EQ(spec_of("torque-speed-31370.toml").pwm_hz, 31370);
  EXPECT_EQ(spec_of("imu.toml").experiment, "imu");
  for (const char* f : {"drop-weight.toml", "torque-speed-3921.toml", "imu.toml"}) {
    EXPECT_TRUE(read_experiment(source_path(std::string("experiments/") + f)).warnings.empty())
        << f;
  }
}

TEST(Experiment, ASwingsAddedMassComesWithItsDistance) {
  const std::string base =
      "format = \"boram-experiment/1\"\nexperiment = \"swing\"\nsample_rate_hz = 500\n"
      "duration_s = 15\n";
  EXPECT_EQ(error_of(base + "added_mass_kg = 0.1\n"),
            "e.toml:5: key 'added_mass_kg' = 0.1: needs added_mass_distance_m and added_mass_kg "
            "together (0 and 0 for the plain body)");
  EXPECT_EQ(error_of(base + "added_mass_kg = 0.1\nadded_mass_distance_m = 0\n"),
            "e.toml:6: key 'added_mass_distance_m' = 0: must be positive with a positive "
            "added_mass_kg, and 0 with 0");
  EXPECT_EQ(error_of(base + "deflection_rad = 3\n"),
            "e.toml:5: key 'deflection_rad' = 3: must be below 2.5 rad");
  EXPECT_EQ(error_of(base + "hold_s = 15\n"),
            "e.toml:5: key 'hold_s' = 15: must come before the end (duration_s)");
  const Experiment e =
      parse_experiment(base + "added_mass_kg = 0.1\nadded_mass_distance_m = 0.12\n", "e.toml");
  EXPECT_EQ(e.spec.added_mass_kg, 0.1);
  EXPECT_EQ(e.spec.added_mass_distance_m, 0.12);
  EXPECT_TRUE(e.warnings.empty());
}

// The servo experiment (docs/servo.md): the bundled pair reads as the
// paper's two controllers; a controller the firmware cannot run, or a rate
// above its limit, names the key.
TEST(Experiment, AServoRunNamesAControllerTheFirmwareCanRun) {
  const ExperimentSpec siso = spec_of("servo-sisotool.toml");
  EXPECT_EQ(siso.experiment, "servo");
  EXPECT_EQ(siso.sample_rate_hz, 50);
  EXPECT_EQ(siso.controller.gain, 7.2686);
  EXPECT_EQ(siso.controller.zeros, (std::vector<double>{-0.9733, 0.9038}));
  EXPECT_EQ(siso.controller.poles, (std::vector<double>{0.71, -0.98}));
  EXPECT_DOUBLE_EQ(siso.step_rad, kPi / 2);
  const ExperimentSpec p2 = spec_of("servo-p2.toml");
  EXPECT_EQ(p2.controller.gain, 2);
  EXPECT_TRUE(p2.controller.poles.empty());
  for (const char* f : {"servo-sisotool.toml", "servo-p2.toml"}) {
    EXPECT_TRUE(read_experiment(source_path(std::string("experiments/") + f)).warnings.empty())
        << f;
  }
  const std::string base =
      "format = \"boram-experiment/1\"\nexperiment = \"servo\"\nsample_rate_hz = 50\n"
      "duration_s = 3\n";
  EXPECT_EQ(error_of(base), "e.toml: missing required key 'controller'");
  EXPECT_EQ(error_of(base + "controller = \"pid:1\"\n"),
            "e.toml:5: key 'controller' = \"pid:1\": the controller 'pid:1': expected p:GAIN or "
            "zpk:GAIN:ZEROS:POLES");
  EXPECT_EQ(error_of(base + "controller = \"zpk:1::0.1,0.2,0.3,0.4\"\n"),
            "e.toml:5: key 'controller' = \"zpk:1::0.1,0.2,0.3,0.4\": has 4 poles; the logging "
            "firmware runs at most 3");
  EXPECT_EQ(error_of(base + "controller = \"p:2\"\nstep_rad = 0\n"),
            "e.toml:6: key 'step_rad' = 0: must be non-zero, at most 100 rad");
  std::string fast = base + "controller = \"p:2\"\n";
  fast.replace(fast.find("= 50"), 4, "= 2000");
  EXPECT_EQ(error_of(fast),
            "e.toml:3: key 'sample_rate_hz' = 2000: must be at most 1000 Hz for a servo run (the "
            "firmware's loop runs in the sample interrupt)");
  const Experiment w = parse_experiment(base + "controller = \"p:2\"\nduties = [0.5]\n", "e.toml");
  ASSERT_EQ(w.warnings.size(), 1u);
  EXPECT_EQ(w.warnings[0],
            "e.toml: key 'duties' applies to torque-speed and validation runs only; "
            "ignored");
}

TEST(Experiment, ErrorsNameFileLineKeyAndValue) {
  EXPECT_EQ(error_of(with("pwm_hz = 31370", "pwm_hz = 1000")),
            "e.toml:5: key 'pwm_hz' = 1000: must be 31370 or 3921 (Timer0 phase-correct, "
            "prescaler 1 or 8)");
  EXPECT_EQ(error_of(with("[0.333, 0.556", "[0.0, 0.556")),
            "e.toml:6: key 'duties' = [0, 0.556, 0.778, 1]: every duty must be non-zero, "
            "in [-1, 1]");
  EXPECT_EQ(error_of(with("duration_s = 28", "duration_s = 20")),
            "e.toml:4: key 'duration_s' = 20: is shorter than the 4 steps need (24 s)");
  EXPECT_EQ(error_of(with("sample_rate_hz = 500", "sample_rate_hz = \"fast\"")),
            "e.toml:3: key 'sample_rate_hz' = \"fast\": must be a number");
  EXPECT_EQ(error_of(with("experiment = \"torque-speed\"", "experiment = \"spin\"")),
            "e.toml:2: key 'experiment' = \"spin\": must be one of drop-weight, torque-speed, "
            "validation, imu, swing, servo, free");
  EXPECT_EQ(error_of(with("step_s = 3.0\n", "")), "e.toml: missing required key 'step_s'");
  EXPECT_EQ(error_of(with("format = \"boram-experiment/1\"", "format = \"x\"")),
            "e.toml:1: key 'format' = \"x\": unknown format (expected \"boram-experiment/1\")");
  EXPECT_EQ(error_of("format = \"boram-experiment/1\"\nexperiment = \"drop-weight\"\n"
                     "sample_rate_hz = 500\nduration_s = 12\npulley_radius_m = 0.0293\n"),
            "e.toml: missing required key 'load_mass_kg'");
  EXPECT_EQ(error_of(kTorqueSpeed + "drop_m = 1\nspeed = 3\n"),
            "e.toml:10: unknown key 'speed'; a misspelt key would leave its value unset (give "
            "--allow-unknown-keys to ignore unknown keys)");
  EXPECT_EQ(error_of(kTorqueSpeed + "rest_ss = 3\n"),
            "e.toml:9: unknown key 'rest_ss' (did you mean 'rest_s'?); a misspelt key would "
            "leave its value unset (give --allow-unknown-keys to ignore unknown keys)");
  testing::AllowUnknownKeys allowed;
  const Experiment e = parse_experiment(kTorqueSpeed + "drop_m = 1\nspeed = 3\n", "e.toml");
  ASSERT_EQ(e.warnings.size(), 2u);
  EXPECT_EQ(e.warnings[0], "e.toml: key 'drop_m' applies to drop-weight runs only; ignored");
  EXPECT_EQ(e.warnings[1], "e.toml:10: unknown key 'speed' ignored");
}

const std::string kValidation =
    "format = \"boram-experiment/1\"\nexperiment = \"validation\"\nsample_rate_hz = 500\n"
    "duration_s = 4\nduties = [0.5, -0.8, 0.0, 1.0]\nsegment_s = [1.0, 0.5, 0.1, 2.0]\n";

std::string validation_with(const std::string& from, const std::string& to) {
  std::string t = kValidation;
  auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return t.replace(at, from.size(), to);
}

TEST(Experiment, ReadsTheBundledValidationRun) {
  const Experiment x = read_experiment(source_path("experiments/validation.toml"));
  EXPECT_TRUE(x.warnings.empty());
  const ExperimentSpec& v = x.spec;
  EXPECT_EQ(v.experiment, "validation");
  ASSERT_EQ(v.duties.size(), v.segment_s.size());
  EXPECT_GT(v.duties.size(), 8u);  // two schedule frames for the firmware
  EXPECT_LE(v.duties.size(), 16u);
  double total = 0, lo = 1, hi = -1, shortest = 1e9, longest = 0;
  for (std::size_t i = 0; i < v.duties.size(); ++i) {
    total += v.segment_s[i];
    lo = std::min(lo, v.duties[i]);
    hi = std::max(hi, v.duties[i]);
    shortest = std::min(shortest, v.segment_s[i]);
    longest = std::max(longest, v.segment_s[i]);
  }
  EXPECT_NEAR(total, v.duration_s, 1e-9);  // the segments fill the run: no rest at the end
  EXPECT_LT(lo, -0.5);                     // both directions
  EXPECT_GT(hi, 0.5);
  EXPECT_GT(longest, 5 * shortest);  // varied lengths
}

TEST(Experiment, ValidationErrorsNameTheKey) {
  EXPECT_EQ(parse_experiment(kValidation, "e.toml").spec.segment_s,
            (std::vector<double>{1.0, 0.5, 0.1, 2.0}));
  EXPECT_EQ(error_of(validation_with("[1.0, 0.5, 0.1, 2.0]", "[1.0, 0.5, 2.0]")),
            "e.toml:6: key 'segment_s' = [1, 0.5, 2]: holds 3 durations for 4 duties (one per "
            "duty)");
  EXPECT_EQ(error_of(validation_with("-0.8", "-1.2")),
            "e.toml:5: key 'duties' = [0.5, -1.2, 0, 1]: every duty must be in [-1, 1]");
  EXPECT_EQ(error_of(validation_with("0.1, 2.0]", "0.0, 2.0]")),
            "e.toml:6: key 'segment_s' = [1, 0.5, 0, 2]: segment 3 must be positive");
  EXPECT_EQ(error_of(validation_with("duration_s = 4", "duration_s = 3.5")),
            "e.toml:4: key 'duration_s' = 3.5: is shorter than the 4 segments (3.6 s)");
  EXPECT_EQ(error_of(validation_with("segment_s = [1.0, 0.5, 0.1, 2.0]\n", "")),
            "e.toml: missing required key 'segment_s'");
  EXPECT_EQ(error_of(validation_with("0.1, 2.0]", "0.001, 2.0]")),
            "e.toml:6: key 'segment_s' = [1, 0.5, 0.001, 2]: segment 3 (0.001 s) is shorter "
            "than one sample at 500 Hz");
  // The firmware counts a segment in 16 bits of samples.
  EXPECT_EQ(error_of("format = \"boram-experiment/1\"\nexperiment = \"validation\"\n"
                     "sample_rate_hz = 500\nduration_s = 400\nduties = [0.5, -0.5]\n"
                     "segment_s = [200, 1]\n"),
            "e.toml:6: key 'segment_s' = [200, 1]: segment 1 (200 s) is 100000 samples at "
            "500 Hz; the logging firmware holds at most 65535 per segment");
  std::string duties = "duties = [", lengths = "segment_s = [";
  for (int i = 0; i < 17; ++i) {
    duties += i ? ", 0.5" : "0.5";
    lengths += i ? ", 0.1" : "0.1";
  }
  EXPECT_EQ(error_of("format = \"boram-experiment/1\"\nexperiment = \"validation\"\n"
                     "sample_rate_hz = 500\nduration_s = 4\n" +
                     duties + "]\n" + lengths + "]\n"),
            "e.toml:5: key 'duties' = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, "
            "0.5, 0.5, 0.5, 0.5, 0.5, 0.5]: holds 17 segments; the logging firmware takes at "
            "most 16");
  // Keys of the other kind warn.
  const Experiment w = parse_experiment(kValidation + "step_s = 1\n", "e.toml");
  ASSERT_EQ(w.warnings.size(), 1u);
  EXPECT_EQ(w.warnings[0], "e.toml: key 'step_s' applies to torque-speed runs only; ignored");
  const Experiment t = parse_experiment(kTorqueSpeed + "segment_s = [1, 2, 3, 4]\n", "e.toml");
  ASSERT_EQ(t.warnings.size(), 1u);
  EXPECT_EQ(t.warnings[0], "e.toml: key 'segment_s' applies to validation runs only; ignored");
}

// A validation run on the ideal motor: the plant's counts follow the closed
// form of consecutive steps with no rests (core/torque_speed_synth.hpp), the
// duty column is the schedule on both wheels, and after the last segment the
// wheels are braked at zero duty.
TEST(Synth, ValidationFollowsTheClosedFormOfStepsWithoutRests) {
  const RobotParams p = paper();
  ExperimentSpec s = spec_of("validation.toml");
  const double tail_s = 1.0;  // braked at duty 0 after the schedule
  s.duration_s += tail_s;
  const SynthRun run = synthesize(p, SimulationParams{}, s, 1);
  const auto n = static_cast<std::size_t>(std::lround(s.duration_s * 500));
  ASSERT_EQ(run.rows.size(), n);
  ASSERT_EQ(run.truth.segments.size(), s.duties.size());

  IdealMotor m;
  m.torque_constant_Nm_per_A = p.torque_constant_Nm_per_A;
  m.resistance_ohm = p.resistance_ohm;
  m.inertia_kgm2 = p.motor_inertia_kgm2;
  m.friction_torque_Nm = p.friction_torque_Nm;
  std::vector<SynthStep> steps;
  for (std::size_t i = 0; i < s.duties.size(); ++i) {
    const bool last = i + 1 == s.duties.size();
    steps.push_back({s.duties[i], s.segment_s[i], last ? tail_s : 0.0, m});
  }
  const SynthTrace ideal = synthesize_torque_speed(steps, p.supply_V, 1.0 / 500, 128, 0);
  ASSERT_GE(ideal.t_s.size(), n);
  int moving_at_a_start = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const SynthRow& r = run.rows[i];
    ASSERT_NEAR(r.t_s, ideal.t_s[i], 1e-9);
    EXPECT_EQ(r.duty_left, ideal.duty[i]) << r.t_s;
    EXPECT_EQ(r.duty_right, r.duty_left) << r.t_s;
    EXPECT_NEAR(static_cast<double>(r.enc_left), static_cast<double>(ideal.counts[i]), 1.0)
        << r.t_s;
    EXPECT_NEAR(static_cast<double>(r.enc_right), static_cast<double>(ideal.counts[i]), 1.0)
        << r.t_s;
  }
  // No full rests: every segment after the first starts from a moving wheel.
  for (std::size_t k = 1; k < run.truth.segments.size(); ++k) {
    const auto i = static_cast<std::size_t>(std::lround(run.truth.segments[k].start_s * 500));
    if (run.rows[i].enc_left != run.rows[i - 10].enc_left) ++moving_at_a_start;
  }
  EXPECT_EQ(moving_at_a_start, static_cast<int>(run.truth.segments.size()) - 1);
  EXPECT_EQ(run.truth.segments.back().end_s, s.duration_s - tail_s);
  EXPECT_EQ(run.rows.back().duty_left, 0);
}

// The drop-weight log's counts follow eqs. 23-25 to the count.
TEST(Synth, DropWeightCountsFollowTheClosedForm) {
  const RobotParams p = paper();
  const ExperimentSpec s = spec_of("drop-weight.toml");
  const SynthRun run = synthesize(p, SimulationParams{}, s, 1);
  ASSERT_EQ(run.rows.size(), 6000u);
  const double a1 = run.truth.accel_rad_s2, a2 = run.truth.decel_rad_s2;
  EXPECT_NEAR(a1, 25.934, 1e-3);                  // close to the paper's measured 26.039
  EXPECT_NEAR(a2, -3.585, 1e-3);                  // the paper: -3.496
  EXPECT_NEAR(run.truth.tau_g_Nm, 0.0156, 1e-4);  // Table 2
  const double t_d = std::sqrt(2 * s.drop_m / (s.pulley_radius_m * a1));
  EXPECT_NEAR(run.truth.detach_time_s - run.truth.release_time_s, t_d, 1e-5);
  const double per_rad = 128 / (2 * kPi);
  for (const SynthRow& row : run.rows) {
    const double t = row.t_s - s.release_s;
    double phi = 0;
    if (t > 0 && t <= t_d) phi = 0.5 * a1 * t * t;
    if (t > t_d) {
      const double w = a1 * t_d, u = std::min(t - t_d, -w / a2);
      phi = 0.5 * a1 * t_d * t_d + w * u + 0.5 * a2 * u * u;
    }
    EXPECT_NEAR(static_cast<double>(row.enc_right), phi * per_rad, 1.0) << row.t_s;
    EXPECT_EQ(row.enc_left, 0);
    EXPECT_EQ(row.duty_right, 0);
  }
}

// A long run reports its progress: the 6000 samples of the bundled 12 s
// drop-weight run at 500 Hz give no call (every 10000 samples), the same
// run at 2500 Hz (30000 samples) one at 4 s and one at 8 s, and the log is
// the same with a callback as without.
TEST(Synth, ProgressIsReportedEveryTenThousandSamples) {
  const RobotParams p = paper();
  ExperimentSpec s = spec_of("drop-weight.toml");
  std::vector<double> calls;
  const auto record = [&](double t_s) { calls.push_back(t_s); };
  const SynthRun short_run = synthesize(p, SimulationParams{}, s, 1, record);
  EXPECT_TRUE(calls.empty());
  EXPECT_EQ(short_run.rows.back().enc_right,
            synthesize(p, SimulationParams{}, s, 1).rows.back().enc_right);
  s.sample_rate_hz = 2500;
  synthesize(p, SimulationParams{}, s, 1, record);
  ASSERT_EQ(calls.size(), 2u);
  EXPECT_DOUBLE_EQ(calls[0], 4.0);
  EXPECT_DOUBLE_EQ(calls[1], 8.0);
}

// Each torque-speed step starts from rest and ends near eq. 26's free speed.
TEST(Synth, TorqueSpeedStepsStartFromRest) {
  const RobotParams p = paper();
  const ExperimentSpec s = spec_of("torque-speed-31370.toml");
  const SynthRun run = synthesize(p, SimulationParams{}, s, 1);
  ASSERT_EQ(run.truth.steps.size(), 4u);
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm;
  for (const SynthTorqueStep& st : run.truth.steps) {
    const auto at = [&run](double t) {
      return run.rows[static_cast<std::size_t>(std::lround(t * 500))];
    };
    // At rest over the 0.5 s before the step.
    if (st.start_s > 0) {
      EXPECT_EQ(at(st.start_s - 0.5).enc_left, at(st.start_s).enc_left);
    }
    EXPECT_EQ(at(st.start_s).duty_left, st.duty);
    EXPECT_EQ(at(st.end_s).duty_left, 0);
    // Free speed (K v / R - tau_f) R / K^2 after 3 s (8 time constants).
    const double w_free = (K * st.duty * 9 / R - p.friction_torque_Nm) * R / (K * K);
    const double w =
        static_cast<double>(at(st.end_s - 0.1).enc_left - at(st.end_s - 0.6).enc_left) / 0.5 * 2 *
        kPi / 128;
    EXPECT_NEAR(w, w_free, 0.02 * w_free + 0.03) << st.duty;
    EXPECT_NEAR(st.ideal_slope_Nm_s_per_rad, -K * K / R, 1e-12);
  }
}

// The IMU run: eq. 21 on the accelerometer counts gives the hand's tilt
// while it moves slowly, and the encoders see -theta (eq. 22 with the wheels
// still on the floor).
TEST(Synth, ImuRunTiltAndEncoderCoupling) {
  const ExperimentSpec s = spec_of("imu.toml");
  const SynthRun run = synthesize(paper(), SimulationParams{}, s, 1);
  EXPECT_NEAR(run.truth.max_abs_theta_rad, s.tilt_amplitude_rad, 0.01);
  for (const SynthRow& row : run.rows) {
    const double th = imu_tilt_rad(s, row.t_s);
    EXPECT_NEAR(static_cast<double>(row.enc_left), -th * 128 / (2 * kPi), 1.0) << row.t_s;
    if (row.t_s < 8) {  // slow swinging: the accelerometers see mostly gravity
      const double est = std::atan2(row.accel_x - 511.5, -(row.accel_y - 511.5));
      EXPECT_NEAR(est, th, 0.04) << row.t_s;
    }
  }
}

TEST(Synth, DeterministicForASeed) {
  SimulationParams sim;
  sim.sensors.accel_noise_V = 0.01;
  sim.sensors.gyro_noise_V = 0.01;
  sim.sensors.gyro_bias_drift_rad_s_per_sqrt_s = 0.001;
  sim.sensors.sample_jitter_s = 1e-4;
  const ExperimentSpec s = spec_of("imu.toml");
  auto gyro = [&](std::uint64_t seed) {
    std::vector<int> out;
    for (const SynthRow& r : synthesize(paper(), sim, s, seed).rows) out.push_back(r.gyro);
    return out;
  };
  EXPECT_EQ(gyro(7), gyro(7));
  EXPECT_NE(gyro(7), gyro(8));
}

TEST(Synth, FreeRunsAreRefused) {
  ExperimentSpec s;
  s.experiment = "free";
  s.duration_s = 1;
  EXPECT_THROW(synthesize(paper(), SimulationParams{}, s, 1), Error);
}

TEST(SynthCli, WritesAReadableLogAndItsTruth) {
  TempDir dir;
  auto r = run_boram({"synth", source_path("experiments/drop-weight.toml"), "--plant",
                      source_path(kPaperRobot), "-o", dir.file("dw.csv"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["rows"].get<int>(), 6000);
  const Log log = read_log(dir.file("dw.csv"));
  EXPECT_EQ(log.experiment, "drop-weight");
  EXPECT_EQ(log.encoder_cpr, 128);
  EXPECT_EQ(log.required_meta_number("load_mass_kg"), 0.059);
  EXPECT_EQ(log.required_meta_number("pulley_radius_m"), 0.0293);
  EXPECT_EQ(log.rows(), 6000u);
  const std::string truth = read_text(dir.file("dw.truth.toml"));
  EXPECT_NE(truth.find("J_kgm2 = 0.00053"), std::string::npos);
  EXPECT_NE(truth.find("tau_f_Nm = 0.0019"), std::string::npos);
  EXPECT_NE(truth.find("detach_time_s = "), std::string::npos);
  // Same seed, same bytes.
  r = run_boram({"synth", source_path("experiments/drop-weight.toml"), "--plant",
                 source_path(kPaperRobot), "-o", dir.file("dw2.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_text(dir.file("dw.csv")), read_text(dir.file("dw2.csv")));
}

TEST(SynthCli, BadExperimentLeavesNoFile) {
  TempDir dir;
  write_text(dir.file("e.toml"), with("pwm_hz = 31370", "pwm_hz = 1000"));
  auto r = run_boram({"synth", dir.file("e.toml"), "--plant", source_path(kPaperRobot), "-o",
                      dir.file("out.csv")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("e.toml:5: key 'pwm_hz' = 1000"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("out.csv")));
  r = run_boram({"synth", dir.file("e.toml"), "-o", dir.file("out.csv")});
  EXPECT_EQ(r.exit_code, 2);  // --plant is required
}

}  // namespace synth_test
}  // namespace boram

namespace boram {
namespace synth_test {

const char* kRobotWith = R"(format = "boram-params/1"
[body]
mass_kg = 0.462
inertia_kgm2 = 0.002
cg_distance_m = 0.06
[wheel]
mass_kg = 0.0295
radius_m = 0.041
[motor]
torque_constant_Nm_per_A = 0.4199
resistance_ohm = 119.1
inertia_kgm2 = 0.00053
friction_torque_Nm = 0.0019
[drive]
supply_V = 9.0
pwm_hz = 31370
[simulation]
)";

std::string simulation_error(const std::string& table) {
  try {
    simulation_params(ParamSet::parse(std::string(kRobotWith) + table, "hw.toml"));
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SimulationParams, ReadsEveryKeyWithItsUnit) {
  const ParamSet set = ParamSet::parse(std::string(kRobotWith) +
                                           "pwm_switching = true\npwm_decay = \"slow\"\n"
                                           "inductance_H = 0.015\ndriver_drop_V = 1.0\n"
                                           "driver_drop_asymmetry_V = -0.3\n"
                                           "gyro_sensitivity_V_per_deg_s = 0.005\n"
                                           "encoder_cpr = 256\nsample_jitter_s = 2e-5\n",
                                       "hw.toml");
  EXPECT_TRUE(set.warnings().empty());
  const SimulationParams s = simulation_params(set);
  EXPECT_TRUE(s.drive.switching);
  EXPECT_TRUE(s.drive.slow_decay);
  EXPECT_EQ(s.drive.inductance_H, 0.015);
  EXPECT_EQ(s.drive.driver_drop_V, 1.0);
  EXPECT_EQ(s.drive.drop_asymmetry_V, -0.3);
  EXPECT_NEAR(s.sensors.gyro_sensitivity_V_per_rad_s, 0.005 * 180 / kPi, 1e-15);
  EXPECT_EQ(s.sensors.encoder_cpr, 256);
  EXPECT_EQ(s.sensors.sample_jitter_s, 2e-5);
  // Without the table: the ideal robot.
  const SimulationParams ideal = simulation_params(ParamSet::parse(kRobotWith, "hw.toml"));
  EXPECT_FALSE(ideal.drive.switching);
  EXPECT_EQ(ideal.drive.driver_drop_V, 0);
  EXPECT_EQ(ideal.sensors.accel_noise_V, 0);
}

TEST(SimulationParams, RejectsBadValuesNamingFileLineAndKey) {
  EXPECT_EQ(simulation_error("pwm_decay = \"medium\"\n"),
            "hw.toml:18: key 'simulation.pwm_decay' = \"medium\": must be \"fast\" or \"slow\"");
  EXPECT_EQ(simulation_error("inductance_H = -1\n"),
            "hw.toml:18: key 'simulation.inductance_H' = -1: must not be negative (an inductance)");
  EXPECT_EQ(simulation_error("encoder_cpr = 12.5\n"),
            "hw.toml:18: key 'simulation.encoder_cpr' = 12.5: must be a whole number (an encoder "
            "resolution, in counts/rev)");
  EXPECT_EQ(
      simulation_error("pwm_switching = 1\n"),
      "hw.toml:18: key 'simulation.pwm_switching' = 1: must be true or false, not an integer");
  // Each direction drops driver_drop_V +- driver_drop_asymmetry_V / 2.
  EXPECT_EQ(simulation_error("driver_drop_V = 0.2\ndriver_drop_asymmetry_V = -0.6\n"),
            "hw.toml:19: key 'simulation.driver_drop_asymmetry_V' = -0.6: leaves one direction's "
            "drop below zero (driver_drop_V = 0.2 V; each direction drops driver_drop_V +- "
            "driver_drop_asymmetry_V / 2)");
  EXPECT_NE(simulation_error("inductance_mH = 15\n")
                .find("hw.toml:18: unknown key 'simulation.inductance_mH' (did you mean "
                      "'simulation.inductance_H'?)"),
            std::string::npos)
      << simulation_error("inductance_mH = 15\n");
  testing::AllowUnknownKeys allowed;
  const ParamSet typo =
      ParamSet::parse(std::string(kRobotWith) + "inductance_mH = 15\n", "hw.toml");
  ASSERT_EQ(typo.warnings().size(), 1u);
  EXPECT_EQ(typo.warnings()[0], "hw.toml:18: unknown key 'simulation.inductance_mH' ignored");
}

}  // namespace synth_test
}  // namespace boram
