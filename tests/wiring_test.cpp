// The board's wiring in one place (src/onboard/boram_wiring.h): the paper's
// L293D wiring and an Uno's TB6612FNG wiring. Each firmware ELF says which it
// is built for (its .boram.wiring section), boram-simrig decodes that
// wiring's pins and refuses a --wiring or a plant driver that disagrees; the
// TB6612 plant is a MOSFET bridge (on-resistance, short-brake slow decay);
// the TB6612 logger's torque-speed run gives the plant's K and R through
// `boram fit motor`, and the TB6612 balancing firmware stands.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "core/plant.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"

namespace boram::testing {
namespace wiring_test {

// A linear circuit in periodic steady state: with the TB6612's short brake in
// the off-time the motor sees duty * supply_V on average through R + R_on,
// whatever L (the mean of L di/dt over a period is zero and nothing clamps),
// so its mean torque is eq. 26 with R + R_on, in both directions and also
// braking against the back-emf (the current reverses, no diode stops it).
TEST(Tb6612Plant, SwitchingMeanTorqueIsEq26WithTheOnResistance) {
  RobotParams p;
  p.torque_constant_Nm_per_A = 0.9454;
  p.resistance_ohm = 229.2;
  p.motor_inertia_kgm2 = 0.00053;
  p.supply_V = 9;
  DriveModel d;
  d.switching = true;
  d.chip = BridgeChip::kTb6612;
  d.slow_decay = true;
  d.on_resistance_ohm = 0.5;
  d.inductance_H = 0.015;
  const double K = p.torque_constant_Nm_per_A, R = p.resistance_ohm + d.on_resistance_ohm;
  for (double hz : {3921.0, 31370.0}) {
    for (double duty : {-0.8, -0.3, 0.2, 0.55, 1.0}) {
      for (double w : {-5.0, 0.0, 3.0, 8.0}) {
        const double want = K * (duty * p.supply_V - K * w) / R;
        EXPECT_NEAR(switching_mean_torque_Nm(p, d, duty, hz, w), want, 1e-6 * K)
            << hz << " Hz, duty " << duty << ", w " << w;
      }
    }
  }
  // The drive model's mean current (core/drive_model.hpp, what fit motor and
  // validate simulate) is the switching plant's.
  HBridge h;
  h.decay = DecayMode::kShortBrake;
  h.on_resistance_ohm = d.on_resistance_ohm;
  h.inductance_H = d.inductance_H;
  const MotorElectrical motor{K, p.resistance_ohm};
  for (double duty : {-0.6, 0.0, 0.4}) {
    for (double w : {-4.0, 6.0}) {
      EXPECT_NEAR(K * hbridge_mean_current_A(motor, h, duty, 31370, 9, K * w),
                  switching_mean_torque_Nm(p, d, duty, 31370, w), 1e-6 * K)
          << duty << " " << w;
    }
  }
  // The L293D's slow decay through a clamp diode is not linear: the same
  // motor with a diode stops its current at zero, and a drop-free L293D with
  // fast decay returns less than the duty's share (a check that the test
  // above can tell the two apart).
  DriveModel l293d = d;
  l293d.chip = BridgeChip::kL293d;
  l293d.on_resistance_ohm = 0;
  l293d.slow_decay = false;
  const double fast = switching_mean_torque_Nm(p, l293d, 0.3, 3921, 8.0);
  EXPECT_GT(std::abs(fast - K * (0.3 * 9 - K * 8.0) / p.resistance_ohm), 1e-4);
}

// Bad driver keys: one error naming the file and key, exit 1.
TEST(Tb6612Params, AnUnknownDriverOrAFastDecayTb6612IsRefusedNamingTheKey) {
  TempDir dir;
  const std::string robot = source_path("datasets/boram-paper/robot.toml");
  auto sim_error = [&](const std::string& table) {
    const std::string f = dir.file("sim.toml");
    write_text(f, "format = \"boram-params/1\"\n[simulation]\n" + table);
    try {
      simulation_params(ParamSet::load({robot, f}));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(sim_error("driver = \"drv8833\"\n").find("sim.toml:3: key 'simulation.driver'"),
            std::string::npos)
      << sim_error("driver = \"drv8833\"\n");
  EXPECT_NE(
      sim_error("driver = \"tb6612\"\npwm_decay = \"fast\"\n").find("key 'simulation.pwm_decay'"),
      std::string::npos);
  // The TB6612 defaults to its data sheet's on-resistance and slow decay.
  const std::string f = dir.file("ok.toml");
  write_text(f, "format = \"boram-params/1\"\n[simulation]\ndriver = \"tb6612\"\n");
  const SimulationParams sp = simulation_params(ParamSet::load({robot, f}));
  EXPECT_EQ(sp.drive.chip, BridgeChip::kTb6612);
  EXPECT_TRUE(sp.drive.slow_decay);
  EXPECT_DOUBLE_EQ(sp.drive.on_resistance_ohm, 0.5);

  // fit motor with a drive.driver it does not know.
  const std::string bad = dir.file("driver.toml");
  write_text(bad, "format = \"boram-params/1\"\n[drive]\ndriver = \"drv8833\"\n");
  RunResult r =
      run_boram({"fit", "motor", source_path("datasets/boram-paper/torque-speed-31370.csv"),
                 "--params", robot, bad});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("driver.toml:3: key 'drive.driver' = \"drv8833\""), std::string::npos)
      << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
}

}  // namespace wiring_test
}  // namespace boram::testing

#if defined(BORAM_HAVE_SIMULATED_BOARD)

#include <fstream>
#include <nlohmann/json.hpp>

#include "background_program.hpp"
#include "cli_runner.hpp"
#include "core/error.hpp"
#include "formats/elf_device.hpp"
#include "formats/log.hpp"
#include "simrig/elf_device.hpp"

namespace boram::testing {
namespace wiring_test {

const std::string kDir = std::string(BORAM_SOURCE_DIR) + "/datasets/";
const std::string kRobot = kDir + "boram-paper/robot.toml";
const std::string kTb6612Hardware = kDir + "uno-tb6612/sim-hardware.toml";
const std::string kTb6612Driver = kDir + "uno-tb6612/driver.toml";

std::string wiring_error(const std::string& elf, const std::string& wiring) {
  try {
    simrig::choose_wiring(elf, wiring);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ElfWiring, EachFirmwareSaysWhichWiringItIsBuiltFor) {
  struct Case {
    const char* elf;
    const char* wiring;
  };
  for (const Case& c :
       {Case{BORAM_FIRMWARE_LOGGER_ELF, "l293d"}, Case{BORAM_FIRMWARE_LOGGER_328P_ELF, "l293d"},
        Case{BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, "l293d"},
        Case{BORAM_FIRMWARE_LOGGER_TB6612_ELF, "tb6612"},
        Case{BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_ELF, "tb6612"}}) {
    EXPECT_EQ(simrig::read_elf_wiring(c.elf).value_or("?"), c.wiring) << c.elf;
    EXPECT_EQ(simrig::choose_wiring(c.elf, ""), c.wiring) << c.elf;
    EXPECT_EQ(simrig::choose_wiring(c.elf, c.wiring), c.wiring) << c.elf;
  }
  // The TB6612 firmware is for the Uno's ATmega328P.
  EXPECT_EQ(read_elf_device(BORAM_FIRMWARE_LOGGER_TB6612_ELF)->name, "atmega328p");
}

TEST(ElfWiring, AMismatchAnUnknownWiringAndASilentElfAreRefused) {
  EXPECT_NE(wiring_error(BORAM_FIRMWARE_LOGGER_TB6612_ELF, "l293d")
                .find("built for the tb6612 wiring, not the l293d of --wiring"),
            std::string::npos);
  EXPECT_NE(wiring_error(BORAM_FIRMWARE_LOGGER_ELF, "tb6612")
                .find("built for the l293d wiring, not the tb6612 of --wiring"),
            std::string::npos);
  EXPECT_NE(wiring_error(BORAM_FIRMWARE_LOGGER_ELF, "drv8833").find("decodes l293d, tb6612 only"),
            std::string::npos);
  // This test program has no .boram.wiring section.
  EXPECT_NE(wiring_error("/proc/self/exe", "").find("does not say which wiring"),
            std::string::npos);
  EXPECT_EQ(simrig::choose_wiring("/proc/self/exe", "tb6612"), "tb6612");
}

// Through the command line: one `error:` line and exit 1 for a --wiring the
// ELF is not built for, and for a plant whose driver is not the wiring's.
TEST(SimrigWiring, AWrongWiringOrPlantDriverIsRefusedWithOneLine) {
  TempDir dir;
  RunResult wrong =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_LOGGER_TB6612_ELF, "--wiring",
                                     "l293d", "--plant", kTb6612Hardware, "--pty", dir.file("a")});
  EXPECT_NE(wrong.err.find("built for the tb6612 wiring, not the l293d of --wiring"),
            std::string::npos)
      << wrong.err;
  RunResult l293d_plant = run_program(
      BORAM_SIMRIG_EXE,
      {"--firmware", BORAM_FIRMWARE_LOGGER_TB6612_ELF, "--plant", kRobot, "--pty", dir.file("b")});
  EXPECT_NE(l293d_plant.err.find("simulation.driver = \"tb6612\""), std::string::npos)
      << l293d_plant.err;
  RunResult tb6612_plant =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_LOGGER_ELF, "--plant",
                                     kTb6612Hardware, "--pty", dir.file("c")});
  EXPECT_NE(tb6612_plant.err.find("simulation.driver = \"l293d\""), std::string::npos)
      << tb6612_plant.err;
  for (const RunResult& r : {wrong, l293d_plant, tb6612_plant}) {
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  }
}

// The TB6612 logger in simavr on the TB6612 plant (the paper's simulated
// motor, K = 0.9454 N m/A, R = 229.2 ohm, behind 0.5 ohm of MOSFETs, PWM
// switched every period with L = 15 mH): the paper's 31.37 kHz torque-speed
// run captured with no loss, and `boram fit motor` finds K within 0.5 % and
// R + R_on (what the wheel sees) within 1 % (measured: K -0.05 %, R
// +0.46 %), claims no L293D drop (the chosen
// structure's drop and the slow-decay candidate's under 0.05 V, against the
// L293D's 1 V), and rejects fast decay, which the short brake does not do.
// The decoding matters: the TB6612's pins read as the L293D's would turn the
// right motor backwards (BIN1 is the L293D's 4A, AIN2 its 3A), which the
// right wheel's validation would show.
TEST(SimrigWiring, TheTb6612LoggerTorqueSpeedRunGivesThePlantsKAndR) {
  TempDir dir;
  const std::string pty = dir.file("uno.pty");
  Simrig rig({"--firmware", BORAM_FIRMWARE_LOGGER_TB6612_ELF, "--plant", kTb6612Hardware, "--pty",
              pty, "--fast"});
  ASSERT_EQ(rig.first_line(10), "ready " + pty);
  const std::string exp = std::string(BORAM_SOURCE_DIR) + "/experiments/torque-speed-31370.toml";
  const std::string log = dir.file("ts.csv");
  RunResult cap =
      run_boram({"capture", "--port", pty, "--experiment", exp, "-o", log, "--params", kRobot});
  ASSERT_EQ(cap.exit_code, 0) << cap.err;
  EXPECT_EQ(read_log(log).meta("frames_lost").value_or("?"), "0");
  // The validation run turns both ways, brakes and coasts in its steps.
  const std::string val = dir.file("val.csv");
  RunResult cap_val = run_boram({"capture", "--port", pty, "--experiment",
                                 std::string(BORAM_SOURCE_DIR) + "/experiments/validation.toml",
                                 "-o", val, "--params", kRobot});
  ASSERT_EQ(cap_val.exit_code, 0) << cap_val.err;
  EXPECT_EQ(rig.stop(), 0);
  RunResult fit = run_boram({"fit", "motor", log, "--params", kRobot, "--json"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const nlohmann::json j = nlohmann::json::parse(fit.out);
  const double K = j["K_Nm_per_A"].get<double>(), R = j["R_ohm"].get<double>();
  RecordProperty("K_error", std::to_string(100 * (K / 0.9454 - 1)) + " %");
  RecordProperty("R_error", std::to_string(100 * (R / 229.7 - 1)) + " %");
  EXPECT_NEAR(K, 0.9454, 0.005 * 0.9454) << fit.out;
  EXPECT_NEAR(R, 229.2 + 0.5, 0.01 * 229.7) << fit.out;
  EXPECT_NE(j["structure"].get<std::string>(), "h-bridge-fast-decay") << fit.out;
  EXPECT_LT(j.value("driver_drop_V", 0.0), 0.05) << fit.out;
  double slow_bic = 0, fast_bic = 0;
  for (const auto& c : j["candidates"]) {
    if (c["structure"] == "h-bridge-slow-decay") {
      EXPECT_LT(c["driver_drop_V"].get<double>(), 0.05) << c;
      slow_bic = c["bic"].get<double>();
    }
    if (c["structure"] == "h-bridge-fast-decay") fast_bic = c["bic"].get<double>();
  }
  EXPECT_GT(fast_bic - slow_bic, 100) << fit.out;

  // Told the robot's driver (drive.driver = "tb6612", R_on 0.5 ohm from the
  // data sheet): the MOSFET bridge's short brake is fitted and chosen, the
  // motor's own R given (R + R_on less the held R_on), the decay reported is
  // the short brake, and the L293D's fast decay is still rejected.
  const std::string identified = dir.file("identified.toml");
  RunResult told = run_boram({"fit", "motor", log, "--params", kRobot, kTb6612Driver, "--json",
                              "--write-params", identified});
  ASSERT_EQ(told.exit_code, 0) << told.err;
  const nlohmann::json t = nlohmann::json::parse(told.out);
  EXPECT_EQ(t["structure"], "mosfet-short-brake") << told.out;
  EXPECT_EQ(t["decay"], "short-brake") << told.out;
  EXPECT_DOUBLE_EQ(t["driver_on_resistance_ohm"].get<double>(), 0.5) << told.out;
  EXPECT_NEAR(t["K_Nm_per_A"].get<double>(), 0.9454, 0.005 * 0.9454) << told.out;
  EXPECT_NEAR(t["R_ohm"].get<double>(), 229.2, 0.01 * 229.2) << told.out;
  EXPECT_NEAR(t["R_ohm"].get<double>(), R - 0.5, 1e-3 * R) << told.out;
  double short_bic = 0;
  fast_bic = 0;
  for (const auto& c : t["candidates"]) {
    EXPECT_NE(c["structure"], "ideal") << c;
    if (c["structure"] == "mosfet-short-brake") short_bic = c["bic"].get<double>();
    if (c["structure"] == "h-bridge-fast-decay") fast_bic = c["bic"].get<double>();
  }
  EXPECT_GT(fast_bic - short_bic, 100) << told.out;

  // That model predicts the held-out validation run, forwards and backwards,
  // on each wheel (each motor's direction pins decoded as the TB6612's), at
  // the floor the 128-count encoder leaves (measured: 96.3 %, as the L293D's
  // 96.2 %).
  for (const char* wheel : {"left", "right"}) {
    RunResult v = run_boram({"validate", val, "--params", kRobot, kTb6612Driver, identified,
                             "--wheel", wheel, "--json"});
    ASSERT_EQ(v.exit_code, 0) << v.err;
    const nlohmann::json vj = nlohmann::json::parse(v.out);
    EXPECT_EQ(vj["drive_model"], "mosfet-short-brake") << v.out;
    EXPECT_EQ(vj["wheel"], wheel) << v.out;
    EXPECT_GE(vj["fit_percent"].get<double>(), 95) << wheel << " " << v.out;
  }
}

// The TB6612 balancing firmware (the committed gains header, designed on
// robot.toml) in simavr on the same robot with the TB6612 driver layered on:
// up through the section 10 scenario, as the L293D firmware on robot.toml.
TEST(SimrigWiring, TheTb6612BalancingFirmwareStaysUpThroughTheScenario) {
  TempDir dir;
  RunResult r =
      run_program(BORAM_SIMRIG_EXE, {"--firmware", BORAM_FIRMWARE_BALANCE_SCENARIO_TB6612_ELF,
                                     "--plant", kRobot, kTb6612Driver, "--apparatus", "balance",
                                     "--duration", "10", "--trace", dir.file("trace.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("stayed up for 10.000 s"), std::string::npos) << r.out;
}

}  // namespace wiring_test
}  // namespace boram::testing

#endif
