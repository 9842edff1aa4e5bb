// boram fit drop-weight end to end (BORAM_EXE): ideal closed-form logs with
// known truth, every malformed log and every refusal (message and exit code),
// and the file of identified parameters.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <toml++/toml.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/drop_weight.hpp"
#include "core/drop_weight_synth.hpp"
#include "core/plant.hpp"
#include "fixtures/drop_weight_synth_log.hpp"
#include "formats/atomic_file.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"
#include "paper_robot.hpp"

namespace boram {
namespace fit_drop_weight_cli_test {

struct Outcome {
  int code;
  std::string out, err;
};

// One folder per test process (CTest runs tests, and other checkouts run
// theirs, at the same time), removed when the process ends.
struct ProcessDir {
  std::string path = ::testing::TempDir() + "/boram_fit_drop_weight_cli-XXXXXX";
  ProcessDir() {
    if (::mkdtemp(path.data()) == nullptr) std::abort();
  }
  ~ProcessDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  ProcessDir(const ProcessDir&) = delete;
  ProcessDir& operator=(const ProcessDir&) = delete;
};

std::string dir() {
  static const ProcessDir d;
  return d.path;
}

Outcome boram(const std::string& args) {
  const std::string out = dir() + "/stdout", err = dir() + "/stderr";
  const std::string cmd = std::string(BORAM_EXE) + " " + args + " >" + out + " 2>" + err;
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_file(out), read_file(err)};
}

std::string write(const std::string& name, const std::string& text) {
  const std::string path = dir() + "/" + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

std::string write_log_file(const std::string& name, const Log& log) {
  const std::string path = dir() + "/" + name;
  write_log(path, log);
  return path;
}

bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

// A failure: exit 1, nothing on stdout, one "error: ..." line on stderr.
void expect_error(const Outcome& r, int code, const std::string& message) {
  EXPECT_EQ(r.code, code) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, "error: " + message + "\n");
}

void expect_error(const Outcome& r, const std::string& message) {
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, "error: " + message + "\n");
}

TEST(FitDropWeightCli, RecoversTheTruthForEitherWheelAndDirection) {
  for (bool right : {false, true}) {
    for (int direction : {1, -1}) {
      DropWeightTruth truth;
      truth.direction = direction;
      truth.encoder_cpr = 256;
      const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(truth, right));
      Outcome r = boram("fit drop-weight " + path + " --json");
      ASSERT_EQ(r.code, 0) << r.err;
      nlohmann::json j = nlohmann::json::parse(r.out);
      for (const char* key :
           {"J_kgm2", "J_kgm2_stddev", "tau_f_Nm", "tau_f_Nm_stddev", "accel_rad_s2",
            "decel_rad_s2", "tau_g_Nm", "detach_time_s", "rmse_rad"}) {
        EXPECT_TRUE(j.contains(key) && j[key].is_number()) << key;
      }
      EXPECT_EQ(j["wheel"], right ? "right" : "left");
      EXPECT_EQ(j["direction"], direction);
      const DropWeightMotion m = ideal_drop_weight_motion(truth);
      EXPECT_NEAR(j["J_kgm2"].get<double>(), truth.inertia_kgm2, 0.01 * truth.inertia_kgm2);
      EXPECT_NEAR(j["tau_f_Nm"].get<double>(), truth.friction_torque_Nm,
                  0.01 * truth.friction_torque_Nm);
      EXPECT_NEAR(j["accel_rad_s2"].get<double>(), m.accel_rad_s2, 0.01 * m.accel_rad_s2);
      EXPECT_NEAR(j["decel_rad_s2"].get<double>(), m.decel_rad_s2, 0.01 * -m.decel_rad_s2);
      EXPECT_NEAR(j["detach_time_s"].get<double>(), m.detach_time_s, 0.004);
      EXPECT_EQ(r.err, "");
    }
  }
}

TEST(FitDropWeightCli, HumanSummaryHasTheTable2Columns) {
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(DropWeightTruth{}));
  Outcome r = boram("fit drop-weight " + path);
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* s : {"w_accel [rad/s^2]", "w_decel [rad/s^2]", "tau_g [N m]", "tau_f [N m]",
                        "J [kg m^2]", "Motor (left)", "residual RMS"}) {
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
  }
}

TEST(FitDropWeightCli, FlagsOverrideTheLogsMassAndRadius) {
  DropWeightTruth truth;
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(truth));
  // tau_g = m_w r_p (g - r_p a1) is linear in m_w, and so is J (eqs. 23-25).
  Outcome r = boram("fit drop-weight " + path + " --json --mass-kg 0.118");
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["J_kgm2"].get<double>(), 2 * truth.inertia_kgm2, 0.02 * truth.inertia_kgm2);
  EXPECT_EQ(j["load_mass_kg"], 0.118);
  r = boram("fit drop-weight " + path + " --json --pulley-radius-m 0.03");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["pulley_radius_m"], 0.03);
}

const char* kHead =
    "# format = boram-log/1\n# experiment = drop-weight\n# encoder_cpr = 128\n"
    "# load_mass_kg = 0.059\n# pulley_radius_m = 0.0293\n"
    "t_s,enc_left,enc_right\n0,0,0\n0.002,1,0\n";

TEST(FitDropWeightCli, MalformedLogs) {
  struct Bad {
    std::string name, text, message;  // message after "<path>"
  };
  const std::vector<Bad> cases = {
      {"empty.csv", "", ": empty file (not a boram log)"},
      {"binary.csv",
       std::string("\x7f"
                   "ELF\x01\x00",
                   6),
       ": not a text log (binary byte 0x01 at offset 4)"},
      {"format.csv", "# format = boram-log/9\n",
       ":1: unknown format 'boram-log/9' (expected boram-log/1)"},
      {"nokey.csv", "# format = boram-log/1\n# experiment = drop-weight\nt_s,enc_left\n",
       ": missing required metadata key 'encoder_cpr' (a '# encoder_cpr = ...' line before the "
       "column header)"},
      {"nocol.csv",
       "# format = boram-log/1\n# experiment = drop-weight\n# encoder_cpr = 4\nt_s,seq\n",
       ":4: missing encoder column in the header (need enc_left or enc_right)"},
      {"notime.csv",
       "# format = boram-log/1\n# experiment = drop-weight\n# encoder_cpr = 4\nenc_left\n",
       ":4: missing required column 't_s' in the header"},
      {"nonnumber.csv", std::string(kHead) + "0.004,two,0\n",
       ":9: column 'enc_left': 'two' is not an integer"},
      {"nonfinite.csv", std::string(kHead) + "inf,2,0\n", ":9: column 't_s': 'inf' is not finite"},
      {"time.csv", std::string(kHead) + "0.002,2,0\n",
       ":9: t_s = 0.002 does not increase (previous row: 0.002)"},
      {"fields.csv", std::string(kHead) + "0.004,2\n",
       ":9: 2 fields, expected 3 as in the header (line 6)"},
  };
  for (const Bad& b : cases) {
    const std::string path = write(b.name, b.text);
    const std::string out = dir() + "/never.toml";
    Outcome r = boram("fit drop-weight " + path + " --json --write-params " + out);
    expect_error(r, path + b.message);
    EXPECT_FALSE(exists(out)) << b.name;
  }
  Outcome r = boram("fit drop-weight " + dir() + "/missing.csv");
  expect_error(r, dir() + "/missing.csv: cannot open log: No such file or directory");
}

TEST(FitDropWeightCli, RefusesWhenTheWheelNeverMoved) {
  DropWeightTruth truth;
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(truth));
  const std::string out = dir() + "/never.toml";
  Outcome r = boram("fit drop-weight " + path + " --wheel right --write-params " + out);
  expect_error(r, path +
                      ": right wheel: the wheel never moved: its count changed by at most 0 "
                      "(need at least 8 counts); was the weight already down? (wind the string "
                      "back onto the rim)");
  EXPECT_FALSE(exists(out));
}

TEST(FitDropWeightCli, WheelColumnMustExistAndExperimentIsChecked) {
  Log log = ideal_drop_weight_log(DropWeightTruth{}, true);
  log.enc_left.clear();
  std::string path = write_log_file("rightonly.csv", log);
  expect_error(boram("fit drop-weight " + path + " --wheel left"),
               path + ": no enc_left column (--wheel left)");
  log.experiment = "free";
  path = write_log_file("free.csv", log);
  Outcome r = boram("fit drop-weight " + path + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["wheel"], "right");
  EXPECT_EQ(r.err, "warning: " + path + ": experiment = 'free', not drop-weight\n");
}

TEST(FitDropWeightCli, RefusesWithoutADetach) {
  // The log ends while the weight still pulls.
  DropWeightTruth truth;
  const DropWeightMotion m = ideal_drop_weight_motion(truth);
  Log log = ideal_drop_weight_log(truth);
  const auto keep = static_cast<std::size_t>((m.detach_time_s - 0.1) * truth.sample_rate_hz);
  for (auto* v : {&log.t_s, &log.duty_left, &log.duty_right}) v->resize(keep);
  for (auto* v : {&log.seq, &log.enc_left, &log.enc_right}) v->resize(keep);
  const std::string path = write_log_file("nodetach.csv", log);
  Outcome r = boram("fit drop-weight " + path);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err.rfind("error: " + path +
                            ": left wheel: no detach found: the wheel was still "
                            "speeding up at the end of its motion",
                        0),
            0u)
      << r.err;
}

TEST(FitDropWeightCli, RefusesAPhaseWithTooFewSamples) {
  DropWeightTruth truth;
  truth.sample_rate_hz = 8;  // about nine samples while accelerating
  const std::string path = write_log_file("slow.csv", ideal_drop_weight_log(truth));
  Outcome r = boram("fit drop-weight " + path);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err.rfind("error: " + path + ": left wheel: the accelerating phase has ", 0), 0u)
      << r.err;
  EXPECT_NE(r.err.find("samples (need at least 10)"), std::string::npos) << r.err;
}

TEST(FitDropWeightCli, RefusesAnUnphysicalInertia) {
  // With a 1 m pulley the measured 26 rad/s^2 exceeds g / r_p: tau_g < 0.
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(DropWeightTruth{}));
  const std::string out = dir() + "/never.toml";
  Outcome r = boram("fit drop-weight " + path + " --pulley-radius-m 1 --write-params " + out);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err.rfind("error: " + path + ": left wheel: J = -", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("kg m^2 is not positive (not physical)"), std::string::npos) << r.err;
  EXPECT_FALSE(exists(out));
}

TEST(FitDropWeightCli, RefusesMissingOrBadSetup) {
  Log log = ideal_drop_weight_log(DropWeightTruth{});
  log.metadata.erase(log.metadata.begin() + 1);  // load_mass_kg
  log.metadata_line.clear();
  ASSERT_FALSE(log.meta("load_mass_kg"));
  const std::string path = write_log_file("nomass.csv", log);
  expect_error(boram("fit drop-weight " + path),
               path +
                   ": missing metadata key 'load_mass_kg' (a '# load_mass_kg = ...' line) and "
                   "no --mass-kg given");
  EXPECT_EQ(boram("fit drop-weight " + path + " --mass-kg 0.059").code, 0);
  // A flag's value out of its plausible range is a usage error (exit 2).
  expect_error(boram("fit drop-weight " + path + " --mass-kg -1"), 2,
               "--mass-kg: -1 is out of range: must be above 0 and at most 50 kg (a hanging "
               "weight's mass) (run with --help for usage)");
  expect_error(boram("fit drop-weight " + path + " --mass-kg 1e300"), 2,
               "--mass-kg: 1e300 is out of range: must be above 0 and at most 50 kg (a hanging "
               "weight's mass) (run with --help for usage)");
  // So is metadata out of its range, as bad input (exit 1).
  Log heavy = ideal_drop_weight_log(DropWeightTruth{});
  for (auto& [k, v] : heavy.metadata) {
    if (k == "load_mass_kg") v = "59";  // grams typed as kilograms
  }
  heavy.metadata_line.clear();
  const std::string heavy_path = write_log_file("heavy.csv", heavy);
  expect_error(boram("fit drop-weight " + heavy_path),
               heavy_path +
                   ": metadata 'load_mass_kg' = 59: must be above 0 and at most 50 kg (a hanging "
                   "weight's mass)");
}

TEST(FitDropWeightCli, EdgeJitterChoosesTheStages) {
  DropWeightTruth truth;
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(truth));
  Outcome r = boram("fit drop-weight " + path + " --json --edge-jitter-counts 0");
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["quantiser_likelihood"], false);
  EXPECT_NEAR(j["J_kgm2"].get<double>(), truth.inertia_kgm2, 0.01 * truth.inertia_kgm2);
  r = boram("fit drop-weight " + path + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["quantiser_likelihood"], true);
  expect_error(boram("fit drop-weight " + path + " --edge-jitter-counts 0.7"),
               "--edge-jitter-counts 0.7: must be in [0, 0.5)");
}

// The simulated robot (boram synth: the plant integrated numerically, not the
// closed form) gives back its own J and tau_f through the whole chain.
TEST(FitDropWeightCli, RecoversTheSimulatedRobotsValues) {
  const std::string log = dir() + "/synth.csv";
  Outcome r =
      boram(std::string("synth ") + BORAM_SOURCE_DIR + "/experiments/drop-weight.toml --plant " +
            BORAM_SOURCE_DIR + "/datasets/boram-paper/robot.toml -o " + log);
  ASSERT_EQ(r.code, 0) << r.err;
  // The truth: the plant's parameter file (docs/firmware.md: with no
  // [simulation] table a fit must give back the file's J and tau_f).
  const RobotParams plant = robot_params(
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml"}));
  const double J = plant.motor_inertia_kgm2;
  const double tau_f = plant.friction_torque_Nm;
  r = boram("fit drop-weight " + log + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["J_kgm2"].get<double>(), J, 0.01 * J);
  EXPECT_NEAR(j["tau_f_Nm"].get<double>(), tau_f, 0.01 * tau_f);
  EXPECT_LT(std::fabs(j["J_kgm2"].get<double>() - J), 5 * j["J_kgm2_stddev"].get<double>());
}

TEST(FitDropWeightCli, UsageErrorsExitTwo) {
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(DropWeightTruth{}));
  EXPECT_EQ(boram("fit drop-weight " + path + " --wheel middle").code, 2);
  EXPECT_EQ(boram("fit drop-weight").code, 2);
  EXPECT_EQ(boram("fit drop-weight " + path + " --no-such-flag").code, 2);
  EXPECT_EQ(boram("fit drop-weight --help").code, 0);
}

const char* kRobot = R"(format = "boram-params/1"
# the user's own file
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
inertia_kgm2 = 0.001
friction_torque_Nm = 0.001
[drive]
supply_V = 9.0
pwm_hz = 31370
)";

TEST(FitDropWeightCli, WritesItsOwnFileThatLayersOverTheRobotFile) {
  DropWeightTruth truth;
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(truth));
  const std::string robot = write("robot.toml", kRobot);
  const std::string ident = dir() + "/identified.toml";
  std::remove(ident.c_str());
  Outcome r = boram("fit drop-weight " + path + " --json --write-params " + ident);
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(read_file(robot), kRobot);  // untouched

  ParamSet layered = ParamSet::load({robot, ident});
  EXPECT_TRUE(layered.warnings().empty());
  RobotParams p = robot_params(layered);
  EXPECT_EQ(p.motor_inertia_kgm2, j["J_kgm2"].get<double>());  // exactly, shortest round trip
  EXPECT_EQ(p.friction_torque_Nm, j["tau_f_Nm"].get<double>());
  EXPECT_EQ(layered.number("motor.inertia_kgm2_stddev"), j["J_kgm2_stddev"].get<double>());
  EXPECT_EQ(p.resistance_ohm, 119.1);  // from the robot file
  EXPECT_EQ(layered.optional_string("provenance.drop_weight.log"), path);
  EXPECT_EQ(layered.optional_string("provenance.drop_weight.boram_version"), BORAM_VERSION);
  EXPECT_NE(layered.optional_string("provenance.drop_weight.command")->find("fit drop-weight"),
            std::string::npos);

  // Another fit's keys in the same file survive an update.
  std::string text = read_file(ident);
  text += "\n[provenance.torque_speed]\nlog = \"ts.csv\"\n";
  text.replace(text.find("[motor]"), 7, "[motor]\nresistance_ohm = 120.5");
  write("identified.toml", text);
  r = boram("fit drop-weight " + path + " --write-params " + ident + " --mass-kg 0.06");
  ASSERT_EQ(r.code, 0) << r.err;
  ParamSet again = ParamSet::load({ident});
  EXPECT_EQ(again.number("motor.resistance_ohm"), 120.5);
  EXPECT_EQ(again.optional_string("provenance.torque_speed.log"), "ts.csv");
  EXPECT_NEAR(again.number("motor.inertia_kgm2"), truth.inertia_kgm2 * 0.06 / 0.059,
              0.01 * truth.inertia_kgm2);
  EXPECT_EQ(again.number("provenance.drop_weight.load_mass_kg"), 0.06);
}

TEST(FitDropWeightCli, NeverRewritesAHandWrittenFile) {
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(DropWeightTruth{}));
  const std::string robot = write("robot.toml", kRobot);
  // Refused before the fit runs, as a usage error (exit 2): the output flag
  // names a file that is not its kind (src/formats/output_guard.hpp).
  Outcome r = boram("fit drop-weight " + path + " --write-params " + robot);
  expect_error(r, 2,
               robot +
                   ": has no [provenance] table, so it is not a file of identified values "
                   "written by boram; not rewriting it (write to a new file, e.g. "
                   "identified.toml, and layer it: boram gains " +
                   robot + " identified.toml)");
  EXPECT_EQ(read_file(robot), kRobot);
  const std::string other = write("notes.toml", "just some notes\n");
  r = boram("fit drop-weight " + path + " --write-params " + other);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("not rewriting it"), std::string::npos) << r.err;
  EXPECT_EQ(read_file(other), "just some notes\n");
}

// A plant run (core/plant.hpp) of the paper's motor as a log: 0.059 kg on
// the 0.0293 m rim, 500 Hz, 128 counts per turn, right wheel.
Log plant_log(double viscous_Nm_s_per_rad, const DriveInput& drive) {
  RobotParams r;
  r.torque_constant_Nm_per_A = 0.4199;
  r.resistance_ohm = 119.1;
  r.motor_inertia_kgm2 = 0.00053;
  r.friction_torque_Nm = 0.0019;
  r.supply_V = 9;
  r.pwm_hz = 31370;
  SimulationParams sim;
  sim.drive.viscous_friction_Nm_s_per_rad = viscous_Nm_s_per_rad;
  Apparatus a = testing::paper_drop_weight_rig();
  SyntheticEncoder enc = plant_drop_weight_encoder(r, sim, a, drive, 1.0, 12, 500);
  Log log;
  log.experiment = "drop-weight";
  log.encoder_cpr = 128;
  log.set_meta("load_mass_kg", "0.059");
  log.set_meta("pulley_radius_m", "0.0293");
  const std::size_t n = enc.t_s.size();
  log.t_s = enc.t_s;
  log.seq.resize(n);
  for (std::size_t i = 0; i < n; ++i) log.seq[i] = static_cast<std::int64_t>(i);
  log.enc_left.assign(n, 0);
  log.enc_right = enc.counts;
  log.duty_left.assign(n, 0.0);
  log.duty_right.assign(n, 0.0);
  return log;
}

TEST(FitDropWeightCli, ViscousFrictionIsChosenReportedAndWritten) {
  const double b = 2e-5;
  const std::string path = write_log_file("viscous.csv", plant_log(b, DriveInput::disconnected()));
  const std::string out = dir() + "/viscous.toml";
  std::remove(out.c_str());
  Outcome r = boram("fit drop-weight " + path + " --json --write-params " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  // Nothing on stderr but the announcement of the file written.
  EXPECT_EQ(r.err.rfind("wrote " + out + " (", 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["friction_model"], "coulomb+viscous");
  EXPECT_NEAR(j["viscous_friction_Nm_s_per_rad"].get<double>(), b, 0.1 * b);
  EXPECT_GT(j["viscous_friction_Nm_s_per_rad_stddev"].get<double>(), 0);
  EXPECT_NEAR(j["J_kgm2"].get<double>(), 0.00053, 0.01 * 0.00053);
  ASSERT_EQ(j["friction_models"].size(), 2u);
  EXPECT_LT(j["friction_models"][1]["bic"].get<double>(),
            j["friction_models"][0]["bic"].get<double>());
  ParamSet written = ParamSet::load({out});
  EXPECT_NEAR(written.number("motor.viscous_friction_Nm_s_per_rad"), b, 0.1 * b);
  EXPECT_EQ(written.optional_string("provenance.drop_weight.friction_model"), "coulomb+viscous");
  // The text summary names the choice and both criteria.
  r = boram("fit drop-weight " + path);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("friction: coulomb+viscous, b = "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("BIC"), std::string::npos);
}

TEST(FitDropWeightCli, CoulombRunWritesZeroViscousFriction) {
  const std::string path = write_log_file("ok.csv", ideal_drop_weight_log(DropWeightTruth{}));
  const std::string out = dir() + "/coulomb.toml";
  std::remove(out.c_str());
  Outcome r = boram("fit drop-weight " + path + " --json --write-params " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["friction_model"], "coulomb");
  EXPECT_EQ(j["viscous_friction_Nm_s_per_rad"], 0.0);
  EXPECT_EQ(j["braking_detected"], false);
  EXPECT_EQ(ParamSet::load({out}).number("motor.viscous_friction_Nm_s_per_rad"), 0.0);
}

TEST(FitDropWeightCli, ClampBrakedRunWarnsAndStillExitsZero) {
  const std::string path = write_log_file("braked.csv", plant_log(0, DriveInput::coasting()));
  Outcome r = boram("fit drop-weight " + path + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: " + path + ": the wheel is braked above "), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("unplug the motor leads for a drop-weight run"), std::string::npos);
  EXPECT_EQ(nlohmann::json::parse(r.out)["braking_detected"], true);
}

TEST(FitDropWeightCli, NegativeViscousFrictionInAParameterFileIsRejected) {
  const std::string p = write("neg.toml",
                              "format = \"boram-params/1\"\n[motor]\n"
                              "viscous_friction_Nm_s_per_rad = -1e-5\n");
  Outcome r = boram("plan-drop --params " + p);
  expect_error(r, p + ":3: key 'motor.viscous_friction_Nm_s_per_rad' = -1e-05: must not be "
                      "negative (a viscous friction)");
}

// plan-drop against eqs. 23-24 computed here, on the paper's robot file.
TEST(PlanDropCli, NumbersMatchTheClosedFormAndSayWhetherToUnplug) {
  const std::string robot = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml";
  Outcome r = boram("plan-drop --params " + robot + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  const double m = 0.059, rp = 0.0293, g = 9.81, J = 0.00053, tf = 0.0019, K = 0.4199;
  const double a1 = (m * g * rp - tf) / (J + m * rp * rp);
  const double w = std::sqrt(2 * a1 * 0.5 / rp);
  const double clamp = 9 + 2 * 0.7;
  EXPECT_NEAR(j["accel_rad_s2"].get<double>(), a1, 1e-9 * a1);
  EXPECT_NEAR(j["detach_rate_rad_s"].get<double>(), w, 1e-9 * w);
  EXPECT_NEAR(j["back_emf_V"].get<double>(), K * w, 1e-9);
  EXPECT_NEAR(j["clamp_V"].get<double>(), clamp, 1e-12);
  const double wc = clamp / K;
  EXPECT_NEAR(j["max_drop_m"].get<double>(), rp * wc * wc / (2 * a1), 1e-9);
  const double A = rp * wc * wc / (2 * 0.5);
  EXPECT_NEAR(j["max_mass_kg"].get<double>(), (tf + A * J) / (g * rp - A * rp * rp), 1e-9);
  EXPECT_EQ(j["leads_must_be_unplugged"], true);
  r = boram("plan-drop --params " + robot);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("UNPLUG THE MOTOR LEADS"), std::string::npos) << r.out;
  // A short drop stays below the clamp voltage.
  r = boram("plan-drop --params " + robot + " --drop-m 0.2 --diode-drop-V 0.7");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("The motor leads may stay connected"), std::string::npos) << r.out;
  // Usage errors exit 2; a bad value exits 1.
  EXPECT_EQ(boram("plan-drop").code, 2);
  r = boram("plan-drop --params " + robot + " --drop-m -1");
  expect_error(r, 2,
               "--drop-m: -1 is out of range: must be above 0 and at most 10 m (a drop height) "
               "(run with --help for usage)");
}

}  // namespace fit_drop_weight_cli_test
}  // namespace boram

namespace boram {
namespace fit_drop_weight_cli_test {

TEST(FitDropWeightCli, AMissingEncoderColumnIsNamedAsTheCause) {
  // The weight hung on the right wheel, but the log lacks enc_right: the
  // left wheel, the only one recorded, never moved.
  Log log = ideal_drop_weight_log(DropWeightTruth{}, true);
  log.enc_right.clear();
  const std::string path = write_log_file("noright.csv", log);
  ASSERT_EQ(read_file(path).find("enc_right"), std::string::npos);
  Outcome r = boram("fit drop-weight " + path);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(r.err.rfind("error: " + path + ": left wheel: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("never moved"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(the log has no enc_right column, so the left wheel is the only one it "
                       "records; if the weight hung on the right wheel, its encoder was not "
                       "logged)"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
}

TEST(FitDropWeightCli, ALogOfAnotherExperimentIsNamedAsSuch) {
  const std::string ts =
      std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/torque-speed-31370.csv";
  Outcome r = boram("fit drop-weight " + ts);
  expect_error(r, ts + ": experiment = torque-speed, not a drop-weight log (its command is boram "
                       "fit torque-speed)");
  const std::string imu = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/imu.csv";
  expect_error(boram("fit drop-weight " + imu),
               imu + ": experiment = imu, not a drop-weight log (its command is boram kalman)");
}

}  // namespace fit_drop_weight_cli_test
}  // namespace boram
