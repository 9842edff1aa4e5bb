#include "simrig/balance_run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace boram::simrig {

BalanceRun run_balance(Rig& rig, const Scenario& s, double trace_period_s) {
  check_scenario(s);
  if (rig.plant().apparatus().kind != ApparatusKind::kBalance) {
    throw Error("run_balance: the rig's apparatus is not the balance");
  }
  if (s.initial_theta_rad != 0) {
    PlantState init = rig.plant().state();
    init.theta_rad = s.initial_theta_rad;
    rig.plant().set_state(init);
    rig.plant().reset_encoders();
  }
  const double supply_V = rig.plant().robot().supply_V;
  BalanceRun r;
  std::vector<std::uint8_t> frame;
  double t0 = -1, next_row = 0;
  bool tilted = false;
  for (;;) {
    rig.step();
    if (t0 < 0 && rig.logging_started()) t0 = rig.time_s();
    if (t0 < 0) {
      if (rig.time_s() > kControlStartTimeout_s) {
        throw Error(fmt::format(
            "the firmware started no control loop in {:g} s of firmware time: it is not the "
            "balancing firmware (the logging firmware waits for boram capture: run it with "
            "--pty and another --apparatus)",
            kControlStartTimeout_s));
      }
      continue;
    }
    const double t = rig.time_s() - t0;
    if (t >= s.duration_s) break;
    if (!r.stayed_up && t >= r.fall_time_s + 0.3) break;
    const ScenarioDisturbance d = scenario_disturbance(s, t);
    rig.plant().set_body_rate_disturbance(d.body_rate_rad_s);
    rig.plant().set_cg_offset(d.cg_offset_rad);
    if (knock_is_a_jump(s) && !tilted && t >= s.theta_step_time_s) {
      PlantState knocked = rig.plant().state();
      knocked.theta_rad += s.theta_step_rad;
      rig.plant().set_state(knocked);
      tilted = true;
    }
    const BoardDrive drive = rig.board().drive();
    const bool driven = !drive.motor[0].coast || !drive.motor[1].coast;
    r.ever_driven = r.ever_driven || driven;
    const PlantState& st = rig.plant().state();
    r.max_abs_theta_rad = std::max(r.max_abs_theta_rad, std::abs(st.theta_rad));
    if (rig.plant().fallen() && r.stayed_up) {
      r.stayed_up = false;
      r.fall_time_s = t;
    }
    if (!r.stayed_up && t >= r.fall_time_s + 0.2) r.driven_after_fall = driven;
    if (t >= next_row) {
      auto volts = [&](const MotorDrive& m) { return m.coast ? 0.0 : m.duty * supply_V; };
      r.trace.push_back({t, st.x_m, st.theta_rad, st.x_dot_m_s, st.theta_dot_rad_s,
                         volts(drive.motor[0]), volts(drive.motor[1]), 0, 0});
      next_row += trace_period_s;
    }
    auto& out = rig.board().uart_out();
    while (!out.empty()) {
      const std::uint8_t b = out.front();
      out.pop_front();
      if (b != 0) {
        if (frame.size() < 256) frame.push_back(b);
        continue;
      }
      std::uint8_t type = 0, seq = 0;
      bb_body body{};
      if (bb_decode(frame.data(), frame.size(), &type, &seq, &body) != 0 && type == BB_TELEMETRY) {
        r.telemetry.push_back(body.telemetry);
        r.step_cycles_max = std::max(r.step_cycles_max, body.telemetry.step_cycles_max);
      }
      frame.clear();
    }
    r.duration_s = t;
  }
  r.steps = rig.board().debug_pin().rise_count;
  r.step_high_cycles = rig.board().debug_pin().high_cycles;
  return r;
}

}  // namespace boram::simrig
