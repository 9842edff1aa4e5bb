// boram fit drop-weight end to end (BORAM_EXE): ideal closed-form logs with
// known truth, every malformed log and every refusal (message and exit code),
// and the file of identified parameters.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/drop_weight_synth.hpp"
#include "io/atomic_file.hpp"
#include "io/drop_weight_synth_log.hpp"
#include "io/log.hpp"
#include "io/params.hpp"

namespace boram {
namespace {

struct Outcome {
  int code;
  std::string out, err;
};

std::string dir() {
  static const std::string d = [] {
    // One folder per test process: CTest runs tests (and other checkouts run
    // theirs) at the same time.
    std::string path = ::testing::TempDir() + "/boram_fit_drop_weight_cli-XXXXXX";
    if (::mkdtemp(path.data()) == nullptr) std::abort();
    return path;
  }();
  return d;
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
                      "(need at least 8 counts)");
  EXPECT_FALSE(exists(out));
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
  expect_error(boram("fit drop-weight " + path + " --mass-kg -1"),
               "--mass-kg -1: must be positive");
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
  Outcome r = boram("fit drop-weight " + path + " --write-params " + robot);
  expect_error(r, robot +
                      ": has no [provenance] table, so it is not a file of identified values "
                      "written by boram; not rewriting it (write to a new file, e.g. "
                      "identified.toml, and layer it: boram gains " +
                      robot + " identified.toml)");
  EXPECT_EQ(read_file(robot), kRobot);
  const std::string other = write("notes.toml", "just some notes\n");
  r = boram("fit drop-weight " + path + " --write-params " + other);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("not rewriting it"), std::string::npos) << r.err;
  EXPECT_EQ(read_file(other), "just some notes\n");
}

}  // namespace
}  // namespace boram
