// The balancing firmware's shared C (src/onboard/boram_balance.c): its gains
// record (every corruption caught, stale and blank records refused), its
// messages, and its control step closed around the project's nonlinear plant
// (src/core/plant.hpp) with IMU noise, a gyro bias and encoder quantisation:
// the paper's section 10 scenario must be survived and agree with `boram
// simulate`'s loop, and gains for another robot, a reversed motor and a tilt
// too large must end with the motors cut. The sketch folder's copies of the
// shared files must be those of src/onboard/.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "core/imu_kalman.hpp"
#include "core/plant.hpp"
#include "formats/kalman_params.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "link/gains_upload.hpp"
#include "onboard/boram_balance.h"
#include "onboard/boram_protocol.h"
#if defined(BORAM_HAVE_SIMULATED_BOARD)
#include "simrig/balance_run.hpp"
#endif

namespace boram {
namespace balance_test {

// The paper's robot, from the file the committed header is made from.
RobotParams paper_robot() {
  static const RobotParams p = robot_params(
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml"}));
  return p;
}

// The record `boram gains --upload` sends (link/gains_upload.hpp).
bb_gains gains_of(const BalanceDesign& d, const KalmanTuning& k = {}) {
  return firmware_gains(d, k, "85964e91");
}

BalanceDesign paper_design() { return design_balance_controller(paper_robot(), 0.02, {}); }

TEST(BalanceRecord, AnUploadCarriesTheCommittedHeadersNumbers) {
  // `boram gains robot.toml filter.toml --upload` sends what the header holds.
  const std::string dir = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/";
  const ParamSet params = ParamSet::load({dir + "robot.toml", dir + "filter.toml"});
  const BalanceDesign d = design_balance_controller(robot_params(params), 0.02, {});
  std::ifstream in(std::string(BORAM_SOURCE_DIR) + "/firmware_balance/boram_gains.h");
  std::stringstream text;
  text << in.rdbuf();
  auto macro = [&](const std::string& name) {
    const std::string h = text.str();
    const std::size_t at = h.find("#define " + name + " ");
    EXPECT_NE(at, std::string::npos) << name;
    return h.substr(at + 9 + name.size(), h.find('\n', at) - at - 9 - name.size());
  };
  std::string hash = macro("BORAM_GAINS_INPUT_HASH");
  hash = hash.substr(1, hash.find('"', 1) - 1);
  const bb_gains g = firmware_gains(d, kalman_tuning(params), hash);
  EXPECT_EQ(g.hash32, static_cast<std::uint32_t>(std::stoul(hash.substr(0, 8), nullptr, 16)));
  EXPECT_EQ(g.ts_us, static_cast<std::uint32_t>(std::stoul(macro("BORAM_TS_US"))));
  EXPECT_EQ(g.k[0], std::stof(macro("BORAM_K_X")));
  EXPECT_EQ(g.k[1], std::stof(macro("BORAM_K_THETA")));
  EXPECT_EQ(g.k[2], std::stof(macro("BORAM_K_X_DOT")));
  EXPECT_EQ(g.k[3], std::stof(macro("BORAM_K_THETA_DOT")));
  EXPECT_EQ(g.nbar, std::stof(macro("BORAM_NBAR")));
  EXPECT_EQ(g.k_integral, std::stof(macro("BORAM_K_X_INTEGRAL")));
  EXPECT_EQ(g.k_u, std::stof(macro("BORAM_K_U_PREV")));
  EXPECT_EQ(g.q_angle, std::stof(macro("BORAM_KALMAN_Q_ANGLE")));
  EXPECT_EQ(g.q_gyro, std::stof(macro("BORAM_KALMAN_Q_GYRO")));
  EXPECT_EQ(g.r_angle, std::stof(macro("BORAM_KALMAN_R_ANGLE")));
}

TEST(BalanceRecord, RoundTripsAndCatchesEveryBitFlip) {
  const bb_gains g = gains_of(paper_design());
  std::uint8_t rec[BB_RECORD_BYTES];
  bb_record_pack(&g, rec);
  bb_gains back{};
  ASSERT_EQ(bb_record_unpack(rec, 20000, &back), BB_RECORD_OK);
  EXPECT_EQ(std::memcmp(&back, &g, sizeof g), 0);
  for (std::size_t byte = 0; byte < sizeof rec; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      std::uint8_t bad[BB_RECORD_BYTES];
      std::memcpy(bad, rec, sizeof rec);
      bad[byte] = static_cast<std::uint8_t>(bad[byte] ^ (1 << bit));
      bb_gains out = g;
      out.k[0] = 12345;
      const std::uint8_t status = bb_record_unpack(bad, 20000, &out);
      EXPECT_NE(status, BB_RECORD_OK) << byte << ":" << bit;
      EXPECT_EQ(out.k[0], 12345.0f);  // left alone
    }
  }
}

TEST(BalanceRecord, BlankStaleAndInvalidRecordsAreRefused) {
  bb_gains g = gains_of(paper_design());
  std::uint8_t rec[BB_RECORD_BYTES];
  bb_gains out{};
  std::memset(rec, 0xff, sizeof rec);  // erased EEPROM
  EXPECT_EQ(bb_record_unpack(rec, 20000, &out), BB_RECORD_BLANK);
  bb_record_pack(&g, rec);
  EXPECT_EQ(bb_record_unpack(rec, 10000, &out), BB_RECORD_STALE);  // designed for 20 ms
  // Another layout, with a CRC that matches it.
  rec[2] = BB_RECORD_LAYOUT + 1;
  const std::uint16_t crc = bf_crc16(rec, BB_RECORD_BYTES - 2);
  rec[BB_RECORD_BYTES - 2] = static_cast<std::uint8_t>(crc >> 8);
  rec[BB_RECORD_BYTES - 1] = static_cast<std::uint8_t>(crc & 0xff);
  EXPECT_EQ(bb_record_unpack(rec, 20000, &out), BB_RECORD_STALE);
  g.k[1] = std::nanf("");
  bb_record_pack(&g, rec);
  EXPECT_EQ(bb_record_unpack(rec, 20000, &out), BB_RECORD_INVALID);
  g = gains_of(paper_design());
  g.r_angle = 0;
  EXPECT_FALSE(bb_gains_valid(&g));
}

TEST(BalanceMessages, GainsAndTelemetryRoundTripAndBitFlipsAreRejected) {
  union bb_body body {};
  body.gains = gains_of(paper_design());
  std::uint8_t wire[BB_MAX_WIRE];
  const std::size_t n = bb_encode(BB_GAINS, 7, &body, wire);
  ASSERT_GT(n, 0u);
  ASSERT_LE(n, sizeof wire);
  EXPECT_EQ(wire[n - 1], 0);
  for (std::size_t i = 0; i + 1 < n; ++i) EXPECT_NE(wire[i], 0);
  std::uint8_t type = 0, seq = 0;
  union bb_body out {};
  ASSERT_EQ(bb_decode(wire, n - 1, &type, &seq, &out), 1);
  EXPECT_EQ(type, BB_GAINS);
  EXPECT_EQ(seq, 7);
  EXPECT_EQ(std::memcmp(&out.gains, &body.gains, sizeof body.gains), 0);
  for (std::size_t byte = 0; byte + 1 < n; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      std::uint8_t bad[BB_MAX_WIRE];
      std::memcpy(bad, wire, n);
      bad[byte] = static_cast<std::uint8_t>(bad[byte] ^ (1 << bit));
      EXPECT_EQ(bb_decode(bad, n - 1, &type, &seq, &out), 0) << byte << ":" << bit;
    }
  }
  body = {};
  body.telemetry = {
      513, BB_MODE_BALANCING, BB_FAULT_IMU, 1, 0.2f, -0.01f, 0.05f, 0.3f, -4.5f, 0.02f, 4321, 6543};
  const std::size_t m = bb_encode(BB_TELEMETRY, 1, &body, wire);
  ASSERT_EQ(bb_decode(wire, m - 1, &type, &seq, &out), 1);
  EXPECT_EQ(type, BB_TELEMETRY);
  EXPECT_EQ(out.telemetry.tick, 513);
  EXPECT_EQ(out.telemetry.theta_rad, -0.01f);
  EXPECT_EQ(out.telemetry.step_cycles_max, 6543);
  // A logger frame is not a balance frame.
  struct bp_message hello {};
  hello.type = BP_HELLO_REQUEST;
  const std::size_t h = bp_encode(&hello, wire);
  EXPECT_EQ(bb_decode(wire, h - 1, &type, &seq, &out), 0);
}

// ---- The control step around the plant ---------------------------------------

struct LoopOptions {
  Scenario scenario;                       // the paper's section 10 by default
  std::array<double, 2> motor_sign{1, 1};  // -1: that motor wired the other way round
  double arm_time_s = 0;
  int latency_pieces = 0;  // the new duty reaches the motors this many 2 ms pieces late
  std::uint64_t seed = 5;  // the plant's sensor noise
};

struct LoopResult {
  bool stayed_up = true;
  double max_abs_theta_rad = 0;
  std::uint8_t final_mode = 0;
  double final_x_m = 0;
  std::vector<double> t_s, theta_rad, x_m, v_V;
  double v_after_cut_V = 0;  // largest |v| commanded after the motors were cut
  bool cut = false;
};

// What the firmware does each period (firmware_balance.ino), with the plant
// in place of the board: sample the sensors, run the shared control step, hold
// the quantised duty on both motors (or coast) for one period, with the
// scenario's disturbances applied as `boram simulate` applies them.
LoopResult run_loop(const bb_gains& g, const RobotParams& plant_p, const SimulationParams& sim,
                    const LoopOptions& o) {
  Apparatus apparatus;
  apparatus.kind = ApparatusKind::kBalance;
  Plant plant(plant_p, sim, apparatus, o.seed);
  PlantState init;
  init.theta_rad = o.scenario.initial_theta_rad;
  plant.set_state(init);
  plant.reset_encoders();
  bb_config cfg{};
  cfg.dt_s = static_cast<float>(g.ts_us) * 1e-6f;
  cfg.rad_per_count = static_cast<float>(2 * kPi / sim.sensors.encoder_cpr);
  cfg.wheel_radius_m = 0.041f;
  cfg.supply_V = 9.0f;
  cfg.arm_time_s = static_cast<float>(o.arm_time_s);
  bk_imu_init(&cfg.imu, 1.0f, 2.5f, 0.005f, 2.5f);  // the paper's IMU, as the plant's
  bb_controller c;
  bb_controller_init(&c, &g);
  const Scenario& s = o.scenario;
  const double ts = cfg.dt_s;
  LoopResult r;
  bool tilted = false;
  DriveInput previous = DriveInput::coasting();
  const auto n = static_cast<long>(std::lround(s.duration_s / ts));
  for (long k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * ts;
    const SensorReading sensed = plant.sense();
    const std::uint16_t adc[4] = {
        static_cast<std::uint16_t>(sensed.reference), static_cast<std::uint16_t>(sensed.accel_x),
        static_cast<std::uint16_t>(sensed.accel_y), static_cast<std::uint16_t>(sensed.gyro)};
    const float x_ref = t >= s.x_step_time_s ? static_cast<float>(s.x_step_m) : 0.0f;
    const float v =
        bb_controller_step(&c, &g, &cfg, adc, static_cast<std::int32_t>(sensed.encoder_counts[0]),
                           static_cast<std::int32_t>(sensed.encoder_counts[1]), x_ref);
    DriveInput in = DriveInput::coasting();
    if (c.mode == BB_MODE_BALANCING) {
      const double duty = std::round(static_cast<double>(v) / 9.0 * 255) / 255;
      in = DriveInput::duties(o.motor_sign[0] * duty, o.motor_sign[1] * duty);
    } else if (k > 0) {
      r.cut = true;
    }
    if (r.cut) r.v_after_cut_V = std::max(r.v_after_cut_V, std::abs(static_cast<double>(v)));
    // One period in 2 ms pieces, the disturbances as boram simulate has them.
    for (int piece = 0; piece < 10; ++piece) {
      const DriveInput& held = piece < o.latency_pieces ? previous : in;
      const double now = t + ts * piece / 10;
      const ScenarioDisturbance d = scenario_disturbance(s, now + 1e-9);
      plant.set_body_rate_disturbance(d.body_rate_rad_s);
      plant.set_cg_offset(d.cg_offset_rad);
      if (knock_is_a_jump(s) && !tilted && now >= s.theta_step_time_s - 1e-9) {
        PlantState knocked = plant.state();
        knocked.theta_rad += s.theta_step_rad;
        plant.set_state(knocked);
        tilted = true;
      }
      plant.step(ts / 10, held);
    }
    previous = in;
    const PlantState& st = plant.state();
    r.max_abs_theta_rad = std::max(r.max_abs_theta_rad, std::abs(st.theta_rad));
    r.t_s.push_back(t + ts);
    r.theta_rad.push_back(st.theta_rad);
    r.x_m.push_back(st.x_m);
    r.v_V.push_back(v);
    if (plant.fallen()) r.stayed_up = false;
  }
  r.final_mode = c.mode;
  r.final_x_m = plant.state().x_m;
  return r;
}

// The sensors of the balance scenario (datasets/boram-paper/imu-noise.toml):
// noise on the IMU, a gyro offset, the paper's encoder (x4 on 32 lines).
SimulationParams noisy_sensors() {
  static const SimulationParams sim = simulation_params(
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/imu-noise.toml"}));
  return sim;
}

struct Agreement {
  double rms_theta_rad = 0, rms_x_m = 0;
};

// The firmware loop against boram simulate's loop on the same plant and
// scenario, sample by sample.
Agreement agreement(const LoopResult& fw, const ClosedLoopResult& ref) {
  double ss_theta = 0, ss_x = 0;
  std::size_t j = 0, count = 0;
  for (std::size_t i = 0; i < fw.t_s.size(); ++i) {
    while (j < ref.trace.size() && ref.trace[j].t_s < fw.t_s[i] - 1e-9) ++j;
    if (j >= ref.trace.size()) break;
    ss_theta += std::pow(fw.theta_rad[i] - ref.trace[j].theta_rad, 2);
    ss_x += std::pow(fw.x_m[i] - ref.trace[j].x_m, 2);
    ++count;
  }
  EXPECT_GT(count, 400u);
  return {std::sqrt(ss_theta / static_cast<double>(count)),
          std::sqrt(ss_x / static_cast<double>(count))};
}

TEST(BalanceLoop, SurvivesTheSection10ScenarioAndAgreesWithSimulate) {
  const BalanceDesign d = paper_design();
  const SimulationParams sim = noisy_sensors();
  // boram simulate's loop: theta and theta_dot measured exactly (no IMU, no
  // filter), no duty quantisation.
  const ClosedLoopResult ref = simulate_closed_loop(d, paper_robot(), sim, Scenario{});
  ASSERT_TRUE(ref.stayed_up);

  // The header's filter constants (the paper's): up through the scenario,
  // but the accelerometer sees the wheels' acceleration and the fast bias
  // state (Q_gyro 0.003) takes it for gyro drift, so theta wanders more than
  // with an exact angle (docs/balancing.md).
  const LoopResult paper = run_loop(gains_of(d), paper_robot(), sim, {});
  ASSERT_TRUE(paper.stayed_up);
  EXPECT_EQ(paper.final_mode, BB_MODE_BALANCING);
  EXPECT_LT(paper.max_abs_theta_rad, 0.3);
  const Agreement a = agreement(paper, ref);
  EXPECT_LT(a.rms_theta_rad, 0.07);
  EXPECT_LT(a.rms_x_m, 0.15);
  // A slow bias (Q_gyro 1e-5, as boram kalman suggests for a 10 s bias time
  // constant) halves the difference.
  const LoopResult slow = run_loop(gains_of(d, {0.001, 1e-5, 0.3}), paper_robot(), sim, {});
  ASSERT_TRUE(slow.stayed_up);
  const Agreement b = agreement(slow, ref);
  EXPECT_LT(b.rms_theta_rad, 0.04);
  EXPECT_LT(b.rms_x_m, 0.08);
  EXPECT_LT(b.rms_theta_rad, 0.75 * a.rms_theta_rad);
  std::printf(
      "firmware loop vs simulate, RMS: paper's filter theta %.4g rad, x %.4g m; slow bias "
      "theta %.4g rad, x %.4g m; max |theta| %.4g, %.4g vs %.4g rad\n",
      a.rms_theta_rad, a.rms_x_m, b.rms_theta_rad, b.rms_x_m, paper.max_abs_theta_rad,
      slow.max_abs_theta_rad, ref.max_abs_theta_rad);
}

TEST(BalanceLoop, TooSmallAnRAngleTrustsTheAccelerometerIntoAFall) {
  // R = 0.01 rad^2 (what a still IMU suggests) lets the wheels' acceleration
  // through as tilt: the robot falls where the paper's R = 0.3 holds it.
  const BalanceDesign d = paper_design();
  const LoopResult r =
      run_loop(gains_of(d, {0.001, 0.003, 0.01}), paper_robot(), noisy_sensors(), {});
  EXPECT_FALSE(r.stayed_up);
  EXPECT_EQ(r.final_mode, BB_MODE_FALLEN);
}

TEST(BalanceLoop, ThePapersFastBiasStateFallsWithLatencyWhereTheFilterFileHolds) {
  // The firmware drives the motors about 1 ms after it samples (the control
  // step's float arithmetic). With 6 ms, over 20 noise seeds: the paper's
  // Q_gyro = 0.003 lets some runs fall after the 0.1 rad step, the
  // Q_gyro = 0.0003 of datasets/boram-paper/filter.toml (the committed
  // header's) none (docs/balancing.md).
  const BalanceDesign d = paper_design();
  int paper_falls = 0, filter_falls = 0;
  double filter_max_theta_rad = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    LoopOptions o;
    o.latency_pieces = 3;
    o.seed = seed;
    if (!run_loop(gains_of(d), paper_robot(), noisy_sensors(), o).stayed_up) ++paper_falls;
    const LoopResult f =
        run_loop(gains_of(d, {0.001, 0.0003, 0.3}), paper_robot(), noisy_sensors(), o);
    if (!f.stayed_up) ++filter_falls;
    filter_max_theta_rad = std::max(filter_max_theta_rad, f.max_abs_theta_rad);
  }
  EXPECT_GE(paper_falls, 2);
  EXPECT_EQ(filter_falls, 0);
  EXPECT_LT(filter_max_theta_rad, 0.25);
  std::printf(
      "6 ms latency, 20 seeds: paper's filter fell %d, filter.toml's %d (max |theta| %.3f rad)\n",
      paper_falls, filter_falls, filter_max_theta_rad);
}

TEST(BalanceLoop, GainsDesignedForAnotherRobotLetItFall) {
  // Gains for a robot whose motor is ten times as strong: far too weak here.
  RobotParams other = paper_robot();
  other.torque_constant_Nm_per_A *= 10;
  const BalanceDesign wrong = design_balance_controller(other, 0.02, {});
  const LoopResult r = run_loop(gains_of(wrong), paper_robot(), noisy_sensors(), {});
  EXPECT_FALSE(r.stayed_up);
  EXPECT_EQ(r.final_mode, BB_MODE_FALLEN);
  EXPECT_TRUE(r.cut);
  EXPECT_EQ(r.v_after_cut_V, 0.0);
}

TEST(BalanceLoop, AReversedMotorFallsAndTheMotorsAreCut) {
  LoopOptions o;
  o.motor_sign = {1, -1};
  const LoopResult one = run_loop(gains_of(paper_design()), paper_robot(), noisy_sensors(), o);
  EXPECT_FALSE(one.stayed_up);
  EXPECT_EQ(one.final_mode, BB_MODE_FALLEN);
  EXPECT_EQ(one.v_after_cut_V, 0.0);
  o.motor_sign = {-1, -1};
  const LoopResult both = run_loop(gains_of(paper_design()), paper_robot(), noisy_sensors(), o);
  EXPECT_FALSE(both.stayed_up);
  EXPECT_EQ(both.final_mode, BB_MODE_FALLEN);
}

TEST(BalanceLoop, ATiltTooLargeIsNotFoughtAndAKnockPastTheLimitCutsTheMotors) {
  // Started at 0.7 rad (beyond the 0.6 rad limit): never armed, motors off.
  LoopOptions o;
  o.scenario.initial_theta_rad = 0.7;
  o.arm_time_s = 0.5;
  LoopResult r = run_loop(gains_of(paper_design()), paper_robot(), noisy_sensors(), o);
  EXPECT_FALSE(r.stayed_up);
  EXPECT_EQ(r.final_mode, BB_MODE_WAITING);
  for (double v : r.v_V) EXPECT_EQ(v, 0.0);
  // Knocked 0.8 rad over at 5 s while balancing: falls, and the motors stop.
  o = LoopOptions{};
  o.scenario.theta_step_kind = ThetaStepKind::kTilt;
  o.scenario.theta_step_rad = 0.8;
  r = run_loop(gains_of(paper_design()), paper_robot(), noisy_sensors(), o);
  EXPECT_FALSE(r.stayed_up);
  EXPECT_EQ(r.final_mode, BB_MODE_FALLEN);
  EXPECT_TRUE(r.cut);
  EXPECT_EQ(r.v_after_cut_V, 0.0);
}

TEST(BalanceLoop, AMissingImuIsAFault) {
  const bb_gains g = gains_of(paper_design());
  bb_config cfg{0.02f, static_cast<float>(2 * kPi / 128), 0.041f, 9.0f, 0.0f, {}, 0};
  bk_imu_init(&cfg.imu, 1.0f, 2.5f, 0.005f, 2.5f);
  bb_controller c;
  bb_controller_init(&c, &g);
  const std::uint16_t ok[4] = {512, 512, 307, 512}, floating[4] = {1023, 1023, 1023, 1023};
  bb_controller_step(&c, &g, &cfg, ok, 0, 0, 0);
  EXPECT_EQ(c.mode, BB_MODE_BALANCING);
  bb_controller_step(&c, &g, &cfg, floating, 0, 0, 0);
  EXPECT_EQ(c.mode, BB_MODE_FAULT);
  EXPECT_EQ(c.faults & BB_FAULT_IMU, BB_FAULT_IMU);
  EXPECT_EQ(bb_controller_step(&c, &g, &cfg, ok, 0, 0, 0), 0.0f);  // latched
}

#if defined(BORAM_HAVE_SIMULATED_BOARD)
// ---- The compiled firmware in simavr ---------------------------------------------

// The scenario build of firmware_balance.ino (the committed header: the
// paper's gains, filter.toml's Q_gyro) on the simulated board standing on the
// floor (simrig/balance_run.hpp, as `boram-simrig --apparatus balance`).
simrig::BalanceRun run_in_simavr(const Scenario& s, std::uint64_t seed = 1,
                                 std::array<int, 2> motor_sign = {1, 1}) {
  simrig::RigOptions ro;
  ro.apparatus.kind = ApparatusKind::kBalance;
  ro.seed = seed;
  ro.motor_sign = motor_sign;
  simrig::Rig rig(BORAM_FIRMWARE_BALANCE_SCENARIO_ELF, paper_robot(), noisy_sensors(), ro);
  return simrig::run_balance(rig, s);
}

TEST(FirmwareBalanceSim, TheCompiledFirmwareBalancesThroughTheSection10Scenario) {
  const simrig::BalanceRun fw = run_in_simavr(Scenario{});
  ASSERT_TRUE(fw.stayed_up);
  EXPECT_LT(fw.max_abs_theta_rad, 0.25);
  ASSERT_FALSE(fw.telemetry.empty());
  const bb_telemetry& last = fw.telemetry.back();
  EXPECT_EQ(last.mode, BB_MODE_BALANCING);
  EXPECT_EQ(last.faults, 0);
  EXPECT_EQ(last.gains_source, 0);  // blank EEPROM: the header's gains
  // 10 Hz telemetry over 10 s.
  EXPECT_NEAR(static_cast<double>(fw.telemetry.size()), 100, 3);
  // One control step every 20 ms.
  EXPECT_NEAR(static_cast<double>(fw.steps), 500, 2);
  // The control step, worst case, against the 20 ms (320000-cycle) period:
  // the float Kalman filter and LQR take about 1 ms.
  const std::uint16_t worst = fw.step_cycles_max;
  EXPECT_GT(worst, 4000);
  EXPECT_LT(worst, 320000 / 10);
  // Against boram simulate's loop on the same plant (exact theta, no filter,
  // no latency, no duty quantisation): docs/balancing.md explains the rest.
  const ClosedLoopResult ref =
      simulate_closed_loop(paper_design(), paper_robot(), noisy_sensors(), Scenario{});
  LoopResult as_loop;
  for (const TraceRow& row : fw.trace) {
    as_loop.t_s.push_back(row.t_s);
    as_loop.theta_rad.push_back(row.theta_rad);
    as_loop.x_m.push_back(row.x_m);
  }
  const Agreement a = agreement(as_loop, ref);
  EXPECT_LT(a.rms_theta_rad, 0.04);
  // x: 0.078 m measured with the firmware of December 2026, 0.080 m once the
  // logger's protocol (compiled into this firmware too) grew the SCHEDULE and
  // back-emf messages: the same physics, a different code layout, another
  // noise draw's worth of difference. The bound leaves room for that, not for
  // a change of behaviour (the host loop below is checked to 0.04 m).
  EXPECT_LT(a.rms_x_m, 0.09);
  // And against the same C control step on the host with the same filter.
  const LoopResult host =
      run_loop(gains_of(paper_design(), {0.001, 0.0003, 0.3}), paper_robot(), noisy_sensors(), {});
  ASSERT_TRUE(host.stayed_up);
  ClosedLoopResult host_trace;
  for (std::size_t i = 0; i < host.t_s.size(); ++i) {
    host_trace.trace.push_back({host.t_s[i], host.x_m[i], host.theta_rad[i], 0, 0, 0, 0, 0, 0});
  }
  const Agreement h = agreement(as_loop, host_trace);
  EXPECT_LT(h.rms_theta_rad, a.rms_theta_rad);
  EXPECT_LT(h.rms_x_m, 0.04);
  std::printf(
      "simavr: control step worst %u cycles (%.3g ms of 20), mean %.0f cycles over %llu steps; "
      "vs simulate RMS theta %.4g rad, x %.4g m; vs the host loop theta %.4g rad, x %.4g m; "
      "max |theta| %.4g rad (host loop %.4g)\n",
      worst, worst / 16000.0,
      fw.steps ? static_cast<double>(fw.step_high_cycles) / static_cast<double>(fw.steps) : 0.0,
      static_cast<unsigned long long>(fw.steps), a.rms_theta_rad, a.rms_x_m, h.rms_theta_rad,
      h.rms_x_m, fw.max_abs_theta_rad, host.max_abs_theta_rad);
}

TEST(FirmwareBalanceSim, StaysUpForEveryNoiseSeed) {
  for (std::uint64_t seed = 2; seed <= 4; ++seed) {
    const simrig::BalanceRun fw = run_in_simavr(Scenario{}, seed);
    EXPECT_TRUE(fw.stayed_up) << "seed " << seed << ": fell at " << fw.fall_time_s;
  }
}

// A knock turns the body through its angle in a short time, and the gyro
// sees the rotation; an angle that jumps with no rate at all (the paper's
// idealised "step in body angle") is seen by no rate sensor, and the filter
// then takes seconds to find it from the accelerometers alone.
TEST(FirmwareBalanceSim, AKnockTheGyroSeesIsSurvivedWhereTheSameAngleAsAJumpIsNot) {
  Scenario s;
  s.impulse_rad_s = 0;
  s.theta_step_kind = ThetaStepKind::kTilt;
  s.theta_step_rad = 0.25;
  s.duration_s = 8;
  ASSERT_EQ(s.theta_step_duration_s, kKnockDuration_s);
  const simrig::BalanceRun knock = run_in_simavr(s);
  EXPECT_TRUE(knock.stayed_up) << "fell at " << knock.fall_time_s;
  // The host loop, which measures theta exactly, survives the knock too.
  EXPECT_TRUE(simulate_closed_loop(paper_design(), paper_robot(), noisy_sensors(), s).stayed_up);
  s.theta_step_duration_s = 0;
  const simrig::BalanceRun jump = run_in_simavr(s);
  EXPECT_FALSE(jump.stayed_up);
}

TEST(FirmwareBalanceSim, TheCompiledFirmwareLeavesTheMotorsOffBeyondTheTiltLimit) {
  Scenario s;
  s.duration_s = 1.5;
  s.initial_theta_rad = 0.7;
  const simrig::BalanceRun fw = run_in_simavr(s);
  EXPECT_FALSE(fw.ever_driven);
  EXPECT_FALSE(fw.stayed_up);
  ASSERT_FALSE(fw.telemetry.empty());
  EXPECT_EQ(fw.telemetry.back().mode, BB_MODE_WAITING);
}

// The balance frames the board sent so far (type and body), taken out.
std::vector<std::pair<std::uint8_t, bb_body>> frames_of(simrig::AvrRig& board) {
  std::vector<std::pair<std::uint8_t, bb_body>> out;
  std::vector<std::uint8_t> frame;
  for (std::uint8_t b : board.uart_out()) {
    if (b != 0) {
      frame.push_back(b);
      continue;
    }
    std::uint8_t type = 0, seq = 0;
    bb_body body{};
    if (bb_decode(frame.data(), frame.size(), &type, &seq, &body) != 0)
      out.emplace_back(type, body);
    frame.clear();
  }
  board.uart_out().clear();
  return out;
}

std::vector<bb_telemetry> telemetry_of(simrig::AvrRig& board) {
  std::vector<bb_telemetry> out;
  for (const auto& [type, body] : frames_of(board)) {
    if (type == BB_TELEMETRY) out.push_back(body.telemetry);
  }
  return out;
}

TEST(FirmwareBalanceSim, UploadedGainsAreStoredAndUsedFromTheNextBootACorruptRecordIsNot) {
  simrig::AvrRig board(BORAM_FIRMWARE_BALANCE_ELF);
  // The IMU at rest, upright: reference 2.5 V, ay at -1 g.
  board.set_adc_counts(0, 512);
  board.set_adc_counts(1, 512);
  board.set_adc_counts(2, 307);
  board.set_adc_counts(3, 512);
  std::uint64_t t = 0;
  auto run_s = [&](double s) {
    t += static_cast<std::uint64_t>(s * simrig::kFcpuHz);
    board.run_until(t);
  };
  run_s(0.3);
  std::vector<bb_telemetry> tm = telemetry_of(board);
  ASSERT_FALSE(tm.empty());
  EXPECT_EQ(tm.back().gains_source, 0);  // blank EEPROM: the header
  // Gains for another robot, as `boram gains --upload` sends them.
  RobotParams other = paper_robot();
  other.torque_constant_Nm_per_A *= 2;
  const BalanceDesign d = design_balance_controller(other, 0.02, {});
  bb_body body{};
  body.gains = firmware_gains(d, KalmanTuning{}, "0123abcd99");
  std::uint8_t wire[BB_MAX_WIRE];
  board.uart_send(wire, bb_encode(BB_GAINS, 0, &body, wire));
  run_s(0.3);
  int acks = 0;
  for (const auto& [type, reply] : frames_of(board)) {
    if (type != BB_GAINS_ACK) continue;
    EXPECT_EQ(reply.ack_status, BB_RECORD_OK);
    ++acks;
  }
  EXPECT_EQ(acks, 1);
  // What EEPROM holds unpacks to exactly what was sent.
  const std::vector<std::uint8_t> record = board.eeprom(0, BB_RECORD_BYTES);
  bb_gains stored{};
  ASSERT_EQ(bb_record_unpack(record.data(), 20000, &stored), BB_RECORD_OK);
  EXPECT_EQ(std::memcmp(&stored, &body.gains, sizeof stored), 0);
  EXPECT_EQ(stored.hash32, 0x0123abcdu);
  // Still the header's until the next boot; then EEPROM's.
  run_s(0.2);
  tm = telemetry_of(board);
  ASSERT_FALSE(tm.empty());
  EXPECT_EQ(tm.back().gains_source, 0);
  board.reset();
  run_s(0.3);
  tm = telemetry_of(board);
  ASSERT_FALSE(tm.empty());
  EXPECT_EQ(tm.back().gains_source, 1);
  // One flipped bit in the stored record: the header again.
  std::vector<std::uint8_t> bad = record;
  bad[10] = static_cast<std::uint8_t>(bad[10] ^ 0x04);
  board.set_eeprom(0, bad);
  board.reset();
  run_s(0.3);
  tm = telemetry_of(board);
  ASSERT_FALSE(tm.empty());
  EXPECT_EQ(tm.back().gains_source, 0);
}

TEST(FirmwareBalanceSim, AReversedMotorFallsAndTheFirmwareCutsTheMotors) {
  Scenario s;
  s.duration_s = 4;
  const simrig::BalanceRun fw = run_in_simavr(s, 1, {1, -1});
  EXPECT_FALSE(fw.stayed_up);
  EXPECT_TRUE(fw.ever_driven);
  EXPECT_FALSE(fw.driven_after_fall);
  ASSERT_FALSE(fw.telemetry.empty());
  EXPECT_EQ(fw.telemetry.back().mode, BB_MODE_FALLEN);
}
#endif

}  // namespace balance_test
}  // namespace boram
