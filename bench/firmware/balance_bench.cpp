// boram-bench-balance: the compiled balancing firmware (its scenario build) in
// simavr through the paper's section 10 scenario, over noise seeds, with the
// committed header's filter and with the paper's (loaded from EEPROM, as
// `boram gains --upload` would): how often it stays up, how far it tilts, how
// long its control step takes against the 20 ms period, how far it is from
// `boram simulate`'s loop, and how fast simavr runs it.
// usage: boram-bench-balance SCENARIO_ELF ROBOT.toml SENSORS.toml [--seeds N]
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "link/gains_upload.hpp"
#include "onboard/boram_balance.h"
#include "simrig/balance_run.hpp"

namespace {

using namespace boram;

// RMS of theta against the reference trace, matched by time.
double rms_theta(const std::vector<TraceRow>& a, const std::vector<TraceRow>& ref) {
  double ss = 0;
  std::size_t j = 0, n = 0;
  for (const TraceRow& row : a) {
    while (j < ref.size() && ref[j].t_s < row.t_s - 1e-9) ++j;
    if (j >= ref.size()) break;
    ss += std::pow(row.theta_rad - ref[j].theta_rad, 2);
    ++n;
  }
  return n ? std::sqrt(ss / static_cast<double>(n)) : NAN;
}

struct Row {
  int up = 0, runs = 0;
  double worst_theta_rad = 0, rms_sum = 0;
  int rms_n = 0;
  std::uint16_t worst_cycles = 0;
  double wall_s = 0, firmware_s = 0;
};

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> pos;
  int seeds = 10;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--seeds") == 0 && i + 1 < argc) {
      seeds = std::atoi(argv[++i]);
    } else {
      pos.emplace_back(argv[i]);
    }
  }
  if (pos.size() != 3 || seeds < 1) {
    fmt::print(stderr,
               "usage: boram-bench-balance SCENARIO_ELF ROBOT.toml SENSORS.toml [--seeds N]\n");
    return 2;
  }
  const RobotParams robot = robot_params(ParamSet::load({pos[1]}));
  const SimulationParams sim = simulation_params(ParamSet::load({pos[1], pos[2]}));
  const BalanceDesign design = design_balance_controller(robot, 0.02, {});
  const ClosedLoopResult ref = simulate_closed_loop(design, robot, sim, Scenario{});
  struct Variant {
    const char* name;
    bool eeprom;
    KalmanTuning kalman;
  };
  const Variant variants[] = {
      {"the header's (filter.toml: Q_gyro 0.0003)", false, {}},
      {"the paper's (Q_gyro 0.003), from EEPROM", true, KalmanTuning{}},
  };
  fmt::print(
      "Balancing firmware (scenario build) on the ATmega168 at 16 MHz in simavr, {} with the "
      "sensors of {}, section 10 scenario (10 s), {} noise seeds\n\n",
      pos[1], pos[2], seeds);
  fmt::print(
      "| Kalman filter | stayed up | max abs theta, worst [rad] | control step worst "
      "[cycles] | of the 20 ms period | RMS theta vs simulate, mean [rad] | simavr speed "
      "[x real time] |\n");
  fmt::print("| --- | --- | --- | --- | --- | --- | --- |\n");
  for (const Variant& v : variants) {
    Row r;
    for (int seed = 1; seed <= seeds; ++seed) {
      simrig::RigOptions ro;
      ro.apparatus.kind = ApparatusKind::kBalance;
      ro.seed = static_cast<std::uint64_t>(seed);
      simrig::Rig rig(pos[0], robot, sim, ro);
      if (v.eeprom) {
        const bb_gains g = firmware_gains(design, v.kalman, "00000000");
        std::vector<std::uint8_t> record(BB_RECORD_BYTES);
        bb_record_pack(&g, record.data());
        rig.board().set_eeprom(0, record);
      }
      const auto t0 = std::chrono::steady_clock::now();
      const simrig::BalanceRun run = simrig::run_balance(rig, Scenario{});
      r.wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      r.firmware_s += run.duration_s;
      ++r.runs;
      if (run.stayed_up) {
        ++r.up;
        r.rms_sum += rms_theta(run.trace, ref.trace);
        ++r.rms_n;
      }
      r.worst_theta_rad = std::max(r.worst_theta_rad, run.max_abs_theta_rad);
      r.worst_cycles = std::max(r.worst_cycles, run.step_cycles_max);
      for (const bb_telemetry& t : run.telemetry) {
        if (v.eeprom && t.gains_source != 1) {
          fmt::print(stderr, "error: the EEPROM record was not used (gains source {})\n",
                     t.gains_source);
          return 1;
        }
      }
    }
    fmt::print("| {} | {} of {} | {:.3f} | {} | {:.1f} % | {} | {:.1f} |\n", v.name, r.up, r.runs,
               std::min(r.worst_theta_rad, 1.5708), r.worst_cycles,
               100.0 * r.worst_cycles / 320000.0,
               r.rms_n ? fmt::format("{:.4f}", r.rms_sum / r.rms_n) : std::string("-"),
               r.firmware_s / r.wall_s);
  }
  return 0;
}
