// The back-emf measurement of K (core/back_emf.hpp, `boram fit back-emf`,
// docs/drop-weight.md "Measuring K from the back-emf"): the divider's closed
// form against Kirchhoff's current law, K from synthetic runs of the bundled
// hardware model against the plant's true K (with an honest standard
// deviation over several seeds), the new parameter keys, the log column, the
// experiment keys, the CONFIGURE option on the wire, and the command's
// refusals.
#include "core/back_emf.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "core/synth.hpp"
#include "formats/experiment.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "formats/synth_output.hpp"
#include "onboard/boram_protocol.h"

namespace boram {
namespace back_emf_test {

using testing::run_boram;
using testing::source_path;
using testing::TempDir;
using testing::write_text;

const std::string kRobot = "datasets/boram-paper/robot.toml";
const std::string kHardware = "datasets/boram-paper/sim-hardware.toml";
constexpr double kGain = 91.0 / (910.0 + 91.0);  // the documented 910k / 91k divider

// The documented divider: V_A5 from the node equation at A5 (the current in
// through R + R1 equals the current out through R2), solved independently of
// the closed form.
TEST(BackEmf, DividerClosedFormSatisfiesKirchhoff) {
  const double r1 = 910e3, r2 = 91e3, rm = 229.2, vb = 2.5;
  for (double e : {-25.0, -3.0, 0.0, 1.5, 12.5, 30.0}) {
    const double v = divider_a5_V(e, vb, r1, r2, rm);
    EXPECT_NEAR((e - v) / (rm + r1), (v - vb) / r2, 1e-15) << e;
    // The documented form without the winding: V_bias (1 - g) + g e.
    const double g = r2 / (r1 + r2);
    EXPECT_NEAR(divider_a5_V(e, vb, r1, r2), vb * (1 - g) + g * e, 1e-12) << e;
  }
  // Zero emf sits at 2.2727 V; the ADC's 0..5 V spans e from -25 V to +30 V.
  EXPECT_NEAR(divider_a5_V(0, 2.5, r1, r2), 2.5 * 910.0 / 1001.0, 1e-12);
  EXPECT_NEAR(divider_a5_V(30, 2.5, r1, r2), 5.0, 0.005);
  EXPECT_NEAR(divider_a5_V(-25, 2.5, r1, r2), 0.0, 1e-9);
  // The middle of a count's step.
  EXPECT_DOUBLE_EQ(adc_count_to_V(465, 5), 465.5 * 5 / 1024);
}

SynthRun emf_run(std::uint64_t seed, double gain = kGain) {
  const ParamSet params = ParamSet::load({source_path(kRobot), source_path(kHardware)});
  ExperimentSpec spec = read_experiment(source_path("experiments/drop-weight.toml")).spec;
  spec.emf_divider_gain = gain;
  spec.emf_wheel = spec.drop_wheel;
  return synthesize(robot_params(params), simulation_params(params), spec, seed);
}

BackEmfData data_of(const SynthRun& run, double gain, int wheel = 1) {
  BackEmfData d;
  for (const SynthRow& r : run.rows) {
    d.t_s.push_back(r.t_s);
    d.counts.push_back(wheel == 0 ? r.enc_left : r.enc_right);
    d.adc.push_back(r.emf_adc);
  }
  d.encoder_cpr = 128;
  d.divider_gain = gain;
  return d;
}

// The bundled hardware model (true K 0.9454 N m/A; the motor's leads on the
// divider, so e = K w_enc exactly; A5 with 5 mV of noise and the RC low-pass):
// K within 1 %, and every error within three of its standard deviations.
TEST(BackEmf, SynthRunsOfTheHardwareModelGiveThePlantsK) {
  const double K = robot_params(ParamSet::load({source_path(kRobot), source_path(kHardware)}))
                       .torque_constant_Nm_per_A;
  ASSERT_NEAR(K, 0.9454, 1e-12);
  double worst_z = 0;
  for (std::uint64_t seed : {1, 2, 3, 4, 5, 6}) {
    const SynthRun run = emf_run(seed);
    ASSERT_GE(run.rows.front().emf_adc, 0);
    const BackEmfFit f = fit_back_emf(data_of(run, kGain));
    EXPECT_NEAR(f.K_Nm_per_A, K, 0.01 * K) << seed;
    ASSERT_GT(f.K_Nm_per_A_stddev, 0) << seed;
    const double z = (f.K_Nm_per_A - K) / f.K_Nm_per_A_stddev;
    EXPECT_LT(std::abs(z), 3) << "seed " << seed << ": K " << f.K_Nm_per_A << " +- "
                              << f.K_Nm_per_A_stddev;
    worst_z = std::max(worst_z, std::abs(z));
    // A5 at zero emf: 2.5 V (1 - g); the RC: 910k || 91k x 100 nF = 8.27 ms.
    EXPECT_NEAR(f.a5_zero_emf_V, 2.5 * (1 - kGain), 1e-3) << seed;
    EXPECT_NEAR(f.filter_tau_s, 8.27e-3, 0.5e-3) << seed;
    EXPECT_FALSE(f.reversed);
  }
  RecordProperty("worst_abs_z", std::to_string(worst_z));
}

// Wrong divider gain in, K scaled by it out (K = a / g): the fit uses g, and a
// gain's uncertainty adds in quadrature.
TEST(BackEmf, DividerGainScalesKAndItsToleranceAddsInQuadrature) {
  const SynthRun run = emf_run(3);
  BackEmfData d = data_of(run, kGain);
  const BackEmfFit a = fit_back_emf(d);
  d.divider_gain = kGain * 1.02;
  const BackEmfFit b = fit_back_emf(d);
  EXPECT_NEAR(b.K_Nm_per_A, a.K_Nm_per_A / 1.02, 1e-9);
  d.divider_gain = kGain;
  d.divider_gain_stddev = 0.0129 * kGain;  // 1 % resistors: (R1/(R1+R2)) sqrt(2) 1 %
  const BackEmfFit c = fit_back_emf(d);
  EXPECT_NEAR(c.K_Nm_per_A_stddev, std::hypot(a.K_Nm_per_A_stddev, 0.0129 * a.K_Nm_per_A), 1e-12);
}

TEST(BackEmf, RefusesAStillWheelASaturatedChannelAndABadGain) {
  const SynthRun run = emf_run(1);
  // The left wheel never turns in a right-wheel drop.
  EXPECT_THROW(fit_back_emf(data_of(run, kGain, 0)), Error);
  BackEmfData d = data_of(run, kGain);
  d.divider_gain = 0;
  EXPECT_THROW(fit_back_emf(d), Error);
  d.divider_gain = 1.0;
  EXPECT_THROW(fit_back_emf(d), Error);
  d = data_of(run, kGain);
  for (std::size_t i = 0; i < d.adc.size(); ++i) {
    if (d.counts[i] != d.counts.front()) {
      d.adc[i + 10] = 1023;
      break;
    }
  }
  EXPECT_THROW(fit_back_emf(d), Error);
}

// A gain too large for the emf: A5 clips at 5 V, and the fit says so rather
// than fitting a clipped channel.
TEST(BackEmf, AGainTooLargeForTheDropIsRefused) {
  const SynthRun run = emf_run(1, 0.2);
  try {
    fit_back_emf(data_of(run, 0.2));
    FAIL() << "a clipped channel was fitted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("outside the divider's range"), std::string::npos)
        << e.what();
  }
}

TEST(BackEmfProtocol, ConfigureCarriesTheEmfOptionInThePwmByte) {
  bp_message m{};
  m.type = BP_CONFIGURE;
  m.seq = 3;
  m.u.configure.experiment = BP_EXP_DROP_WEIGHT;
  m.u.configure.pwm = BP_PWM_3921_HZ;
  m.u.configure.options = BP_OPT_EMF_A5;
  m.u.configure.sample_rate_hz = 500;
  std::uint8_t wire[BP_MAX_WIRE];
  const std::size_t n = bp_encode(&m, wire);
  // The frame keeps its length: the option rides in the pwm byte.
  EXPECT_EQ(bp_body_length(BP_CONFIGURE), 19 + 2 * BP_MAX_DUTIES);
  std::uint8_t payload[BP_MAX_PAYLOAD];
  ASSERT_GT(bf_cobs_decode(wire, n - 1, payload, sizeof payload), 3u);
  EXPECT_EQ(payload[3], BP_OPT_EMF_A5 | BP_PWM_3921_HZ);
  bp_message back;
  ASSERT_EQ(bp_decode(wire, n - 1, &back), 1);
  EXPECT_EQ(back.u.configure.pwm, BP_PWM_3921_HZ);
  EXPECT_EQ(back.u.configure.options, BP_OPT_EMF_A5);
  EXPECT_EQ(back.u.configure.experiment, BP_EXP_DROP_WEIGHT);
  // Without the option the byte is the PWM alone, as before.
  m.u.configure.options = 0;
  bp_encode(&m, wire);
  ASSERT_GT(bf_cobs_decode(wire, n - 1, payload, sizeof payload), 3u);
  EXPECT_EQ(payload[3], BP_PWM_3921_HZ);
  // The sample flag: bit 4, apart from the driver-on flag that would make it
  // a step index.
  EXPECT_EQ(BP_FLAG_EMF_A5, 1 << BP_FLAG_STEP_SHIFT);
  EXPECT_EQ(BP_FLAG_EMF_A5 & BP_FLAG_DRIVER_ON, 0);
}

TEST(BackEmfLog, TheEmfColumnRoundTripsAndHoldsTenBitCounts) {
  const std::string head =
      "# format = boram-log/1\n# experiment = drop-weight\n# encoder_cpr = 128\n"
      "t_s,enc_right,emf_adc\n";
  Log log = parse_log(head + "0,0,465\n0.002,1,470\n", "x.csv");
  ASSERT_EQ(log.emf_adc.size(), 2u);
  EXPECT_EQ(log.emf_adc[1], 470);
  const Log back = parse_log(format_log(log), "y.csv");
  EXPECT_EQ(back.emf_adc, log.emf_adc);
  EXPECT_THROW(parse_log(head + "0,0,1024\n", "x.csv"), Error);
  EXPECT_THROW(parse_log(head + "0,0,46.5\n", "x.csv"), Error);
  // Optional: a log without it reads as before.
  EXPECT_TRUE(parse_log("# format = boram-log/1\n# experiment = drop-weight\n# encoder_cpr = "
                        "128\nt_s,enc_right\n0,0\n",
                        "z.csv")
                  .emf_adc.empty());
}

TEST(BackEmfExperiment, DropWeightTakesTheDividerGainAndWheel) {
  const std::string base =
      "format = \"boram-experiment/1\"\nexperiment = \"drop-weight\"\nsample_rate_hz = 500\n"
      "duration_s = 12\nload_mass_kg = 0.059\npulley_radius_m = 0.0293\nwheel = \"right\"\n";
  Experiment e = parse_experiment(base + "emf_divider_gain = 0.0909\n", "e.toml");
  EXPECT_DOUBLE_EQ(e.spec.emf_divider_gain, 0.0909);
  EXPECT_EQ(e.spec.emf_wheel, 1);
  e = parse_experiment(base + "emf_divider_gain = 0.0909\nemf_wheel = \"left\"\n", "e.toml");
  EXPECT_EQ(e.spec.emf_wheel, 0);
  EXPECT_THROW(parse_experiment(base + "emf_divider_gain = 1.5\n", "e.toml"), Error);
  EXPECT_THROW(parse_experiment(base + "emf_divider_gain = 0\n", "e.toml"), Error);
  EXPECT_THROW(parse_experiment(base + "emf_divider_gain = 0.1\nemf_wheel = \"up\"\n", "e.toml"),
               Error);
}

TEST(BackEmfParams, TheMeasuredKKeysAreKnownAndChecked) {
  const std::string head = "format = \"boram-params/1\"\n[motor]\n";
  const ParamSet ok = ParamSet::parse(head +
                                          "measured_torque_constant_Nm_per_A = 0.95\n"
                                          "measured_torque_constant_Nm_per_A_stddev = 0.004\n",
                                      "p.toml");
  EXPECT_TRUE(ok.warnings().empty());
  EXPECT_THROW(ParamSet::parse(head + "measured_torque_constant_Nm_per_A = 0\n", "p.toml"), Error);
  EXPECT_THROW(ParamSet::parse(head + "measured_torque_constant_Nm_per_A_stddev = -1\n", "p.toml"),
               Error);
}

// The command end to end on a synthesised log: K within 1 %, the JSON keys,
// the parameter file, and one error line with exit 1 for each refusal.
TEST(BackEmfCli, FitsASynthLogWritesTheMeasuredKAndRefusesBadInput) {
  TempDir dir;
  const std::string exp = dir.file("dw-emf.toml");
  write_text(exp, testing::read_text(source_path("experiments/drop-weight.toml")) +
                      "emf_divider_gain = 0.0909091\n");
  const std::string log = dir.file("emf.csv");
  testing::RunResult s = run_boram({"synth", exp, "--plant", source_path(kRobot),
                                    source_path(kHardware), "-o", log, "--seed", "4"});
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const std::string params = dir.file("identified.toml");
  testing::RunResult r = run_boram({"fit", "back-emf", log, "--json", "--divider-gain-stddev",
                                    "0.0012", "--write-params", params});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"K_Nm_per_A", "K_Nm_per_A_stddev", "bias_V", "rmse_V_s", "samples"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_NEAR(j["K_Nm_per_A"].get<double>(), 0.9454, 0.01 * 0.9454);
  EXPECT_EQ(j["wheel"], "right");
  // The divider's 1.3 % dominates the standard deviation.
  EXPECT_GT(j["K_Nm_per_A_stddev"].get<double>(), 0.012 * 0.9454);
  const ParamSet written = ParamSet::load({params});
  EXPECT_NEAR(written.number("motor.measured_torque_constant_Nm_per_A"),
              j["K_Nm_per_A"].get<double>(), 1e-9);
  EXPECT_NEAR(written.number("motor.measured_torque_constant_Nm_per_A_stddev"),
              j["K_Nm_per_A_stddev"].get<double>(), 1e-9);
  EXPECT_NE(testing::read_text(params).find("[provenance.back_emf]"), std::string::npos);

  auto refused = [](const std::vector<std::string>& args, const std::string& needle) {
    testing::RunResult x = run_boram(args);
    EXPECT_EQ(x.exit_code, 1) << x.err;
    EXPECT_EQ(std::count(x.err.begin(), x.err.end(), '\n'), 1) << x.err;
    EXPECT_EQ(x.err.rfind("error: ", 0), 0u) << x.err;
    EXPECT_NE(x.err.find(needle), std::string::npos) << x.err;
  };
  refused({"fit", "back-emf", source_path("datasets/boram-paper/drop-weight.csv")}, "emf_adc");
  refused({"fit", "back-emf", log, "--wheel", "left", "--divider-gain-stddev", "0"}, "never moved");
  refused({"fit", "back-emf", log, "--divider-gain", "0", "--divider-gain-stddev", "0"},
          "--divider-gain 0");
  refused({"fit", "back-emf", log, "--divider-gain", "-0.1", "--divider-gain-stddev", "0"},
          "--divider-gain");
}

}  // namespace back_emf_test
}  // namespace boram
