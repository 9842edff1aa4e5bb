#include "core/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <random>
#include <sstream>

#include "core/error.hpp"
#include "core/mpu6050.hpp"

namespace boram {

void check_scenario(const Scenario& s) {
  auto fail = [](const char* what, double v) {
    std::ostringstream why;
    why << "scenario: " << what << " = " << v;
    throw Error(why.str());
  };
  if (!(s.duration_s > 0) || !std::isfinite(s.duration_s) || s.duration_s > 3600) {
    fail("duration_s must be in (0, 3600] s", s.duration_s);
  }
  if (!(std::abs(s.initial_theta_rad) < kPi / 2)) {
    fail("initial_theta_rad must be within +-pi/2", s.initial_theta_rad);
  }
  if (!(s.theta_step_duration_s >= 0) || s.theta_step_duration_s > 1) {
    fail("theta_step_duration_s must be in [0, 1] s", s.theta_step_duration_s);
  }
  if (s.impulse_rad_s != 0 && !(s.impulse_period_s > 0)) {
    fail("impulse_period_s must be positive", s.impulse_period_s);
  }
  if (s.impulse_width_s < 0 || (s.impulse_period_s > 0 && s.impulse_width_s > s.impulse_period_s)) {
    fail("impulse_width_s must be in [0, impulse_period_s]", s.impulse_width_s);
  }
  for (double v : {s.x_step_m, s.x_step_time_s, s.impulse_rad_s, s.impulse_start_s,
                   s.theta_step_rad, s.theta_step_time_s, s.theta_step_duration_s}) {
    if (!std::isfinite(v)) fail("every value must be finite; got", v);
  }
}

namespace {

// The scenario's ranges and a usable gain scale, before any run.
void check_inputs(const Scenario& scenario, const ClosedLoopOptions& options) {
  check_scenario(scenario);
  if (!(options.gain_scale > 0) || !std::isfinite(options.gain_scale)) {
    throw Error("gain scale = " + std::to_string(options.gain_scale) + " must be positive");
  }
  if (!(options.actuation_delay_s >= 0) || !(options.actuation_delay_s < 1)) {
    throw Error("actuation delay = " + std::to_string(options.actuation_delay_s) +
                " s must be in [0, 1) s");
  }
  if (!(std::abs(options.cg_offset_rad) < 0.5)) {
    throw Error("CG offset = " + std::to_string(options.cg_offset_rad) +
                " rad must be within +-0.5 rad");
  }
  if (!(std::abs(options.slope_rad) < 0.5)) {
    throw Error("slope = " + std::to_string(options.slope_rad) + " rad must be within +-0.5 rad");
  }
}

}  // namespace

ScenarioDisturbance scenario_disturbance(const Scenario& s, double t) {
  ScenarioDisturbance d;
  if (s.impulse_rad_s != 0 && t >= s.impulse_start_s) {
    const double phase = std::fmod(t - s.impulse_start_s, s.impulse_period_s);
    if (phase < s.impulse_width_s) d.body_rate_rad_s = s.impulse_rad_s;
  }
  if (s.theta_step_kind == ThetaStepKind::kCg && t >= s.theta_step_time_s) {
    d.cg_offset_rad = s.theta_step_rad;
  }
  if (s.theta_step_kind == ThetaStepKind::kTilt && !knock_is_a_jump(s) &&
      t >= s.theta_step_time_s && t < s.theta_step_time_s + s.theta_step_duration_s) {
    d.body_rate_rad_s += s.theta_step_rad / s.theta_step_duration_s;
  }
  return d;
}

bool knock_is_a_jump(const Scenario& s) {
  return s.theta_step_kind == ThetaStepKind::kTilt && s.theta_step_duration_s == 0;
}

namespace {

// Every time at which the disturbances change, sorted.
std::vector<double> event_times(const Scenario& s) {
  std::vector<double> t;
  if (s.impulse_rad_s != 0) {
    for (double start = s.impulse_start_s; start < s.duration_s; start += s.impulse_period_s) {
      t.push_back(start);
      t.push_back(start + s.impulse_width_s);
    }
  }
  if (s.theta_step_rad != 0) {
    t.push_back(s.theta_step_time_s);
    if (s.theta_step_kind == ThetaStepKind::kTilt && !knock_is_a_jump(s)) {
      t.push_back(s.theta_step_time_s + s.theta_step_duration_s);
    }
  }
  std::sort(t.begin(), t.end());
  return t;
}

ClosedLoopResult run(const BalanceDesign& design, const RobotParams& p, const SimulationParams& sim,
                     const Scenario& s, const ClosedLoopOptions& o, bool keep_trace) {
  Apparatus apparatus;
  apparatus.kind = ApparatusKind::kBalance;
  Plant plant(p, sim, apparatus, o.noise_seed);
  plant.set_slope(o.slope_rad);
  PlantState init;
  init.theta_rad = s.initial_theta_rad;
  plant.set_state(init);
  plant.reset_encoders();

  ClosedLoopResult out;
  out.duration_s = s.duration_s;
  out.voltage_limit_V =
      sim.drive.voltage_limit_V > 0 ? std::min(sim.drive.voltage_limit_V, p.supply_V) : p.supply_V;
  const double ts = design.ts_s;
  const int chunks = std::max(1, static_cast<int>(std::lround(ts / o.trace_period_s)));
  const std::vector<double> events = event_times(s);
  const double cpr = sim.sensors.encoder_cpr, r = p.wheel_radius_m;
  const auto n_samples = static_cast<long>(std::ceil(s.duration_s / ts - 1e-9));
  double x_prev = 0;
  double xi = 0, v_prev = 0;  // the integrator (m s) and the previous command
  bb_controller firmware{};
  if (o.firmware) bb_controller_init(&firmware, &o.firmware->gains);
  // An MPU-6050 build's sensor, set to the build's full scales (as the
  // firmware sets the rig's), its noise drawn from a stream of its own.
  std::mt19937_64 mpu_rng(o.noise_seed ^ 0x6d70753630353055ULL);
  std::array<std::int16_t, 6> mpu_burst{};
  const double mpu_accel_lsb_per_g = mpu6050_build_accel_lsb_per_g(),
               mpu_gyro_lsb_per_rad_s = mpu6050_build_gyro_lsb_per_deg_s() * 180 / kPi;
  const double delay = o.actuation_delay_s;
  // The commands not yet in effect, each with the time it takes effect.
  std::deque<std::pair<double, DriveInput>> pending;
  DriveInput active = DriveInput::duties(0, 0);
  long saturated = 0;
  bool tilted = false;
  for (long k = 0; k < n_samples && !plant.fallen(); ++k) {
    const double t = static_cast<double>(k) * ts;
    SensorReading sensed = plant.sense();
    const double x_ref = t >= s.x_step_time_s ? s.x_step_m : 0;
    double v = 0, x_est = 0;
    DriveInput input;
    if (o.firmware) {
      // The firmware's step on what its ADC and counters read.
      std::uint16_t adc[4] = {
          static_cast<std::uint16_t>(sensed.reference), static_cast<std::uint16_t>(sensed.accel_x),
          static_cast<std::uint16_t>(sensed.accel_y), static_cast<std::uint16_t>(sensed.gyro)};
      if (o.firmware->config.imu_mpu6050 != 0) {
        // An MPU-6050 build reads the burst it started at the previous
        // period (firmware_balance.ino): the sample one period old, the
        // first period the set-up's own burst, taken at the start.
        const std::array<std::int16_t, 6> now =
            mpu6050_sample(mpu6050_motion(sensed), mpu6050_noise(sim.sensors, sensed),
                           mpu_accel_lsb_per_g, mpu_gyro_lsb_per_rad_s, mpu_rng);
        const std::array<std::int16_t, 6>& burst = k == 0 ? now : mpu_burst;
        adc[0] = 0;
        adc[1] = static_cast<std::uint16_t>(burst[0]);
        adc[2] = static_cast<std::uint16_t>(burst[1]);
        adc[3] = static_cast<std::uint16_t>(burst[5]);
        mpu_burst = now;
      }
      v = bb_controller_step(&firmware, &o.firmware->gains, &o.firmware->config, adc,
                             static_cast<std::int32_t>(sensed.encoder_counts[0]),
                             static_cast<std::int32_t>(sensed.encoder_counts[1]),
                             static_cast<float>(x_ref));
      x_est = firmware.state[0];
      out.max_abs_voltage_V = std::max(out.max_abs_voltage_V, std::abs(v));
      if (std::abs(v) >= o.firmware->config.supply_V) ++saturated;
      if (firmware.mode == BB_MODE_BALANCING) {
        input = DriveInput::duties(
            bb_drive_duty(&o.firmware->drive[0], static_cast<float>(v), 255) / 255.0,
            bb_drive_duty(&o.firmware->drive[1], static_cast<float>(v), 255) / 255.0);
      } else {
        input = DriveInput::coasting();
      }
    } else {
      // Encoder counts (quantised), theta and theta_dot (exact).
      const PlantState& st = plant.state();
      const double theta_rate = st.theta_dot_rad_s + scenario_disturbance(s, t).body_rate_rad_s;
      // Eq. 22: the wheel's inertial angle is the encoder's plus the body's.
      x_est = r * (2 * kPi * static_cast<double>(sensed.encoder_counts[0]) / cpr + st.theta_rad -
                   s.initial_theta_rad);
      const double x_dot_est = k == 0 ? 0 : (x_est - x_prev) / ts;
      x_prev = x_est;
      const Eigen::Vector4d xhat(x_est, st.theta_rad, x_dot_est, theta_rate);
      const double v_cmd = o.gain_scale * (-(design.K * xhat)(0) + design.Nbar * x_ref -
                                           design.K_integral * xi - design.K_u * v_prev);
      out.max_abs_voltage_V = std::max(out.max_abs_voltage_V, std::abs(v_cmd));
      v = std::clamp(v_cmd, -out.voltage_limit_V, out.voltage_limit_V);
      const bool clipped = std::abs(v_cmd) > out.voltage_limit_V;
      if (clipped) ++saturated;
      if (design.integral && !clipped) xi += ts * (x_est - x_ref);
      v_prev = v;
      input = o.drive_inverse ? DriveInput::duties(drive_inverse_duty((*o.drive_inverse)[0], v),
                                                   drive_inverse_duty((*o.drive_inverse)[1], v))
                              : DriveInput::duties(v / p.supply_V, v / p.supply_V);
    }
    pending.emplace_back(t + delay, input);
    // Hold each command from when it takes effect, in chunks cut at the
    // disturbances' edges and at the commands' effect times.
    for (int c = 0; c < chunks; ++c) {
      const double t0 = t + ts * c / chunks, t1 = t + ts * (c + 1) / chunks;
      double now = t0;
      while (now < t1 - 1e-12) {
        while (!pending.empty() && pending.front().first <= now + 1e-12) {
          active = pending.front().second;
          pending.pop_front();
        }
        double until = t1;
        auto next = std::upper_bound(events.begin(), events.end(), now + 1e-12);
        if (next != events.end() && *next < until) until = *next;
        if (!pending.empty()) until = std::min(until, pending.front().first);
        const ScenarioDisturbance d = scenario_disturbance(s, now + 1e-12);
        plant.set_body_rate_disturbance(d.body_rate_rad_s);
        plant.set_cg_offset(d.cg_offset_rad + o.cg_offset_rad);
        if (knock_is_a_jump(s) && !tilted && now >= s.theta_step_time_s - 1e-12) {
          PlantState knocked = plant.state();
          knocked.theta_rad += s.theta_step_rad;
          plant.set_state(knocked);
          tilted = true;
        }
        plant.step(until - now, active);
        now = until;
      }
      const PlantState& ps = plant.state();
      out.max_abs_theta_rad = std::max(out.max_abs_theta_rad, std::abs(ps.theta_rad));
      if (plant.fallen() && out.stayed_up) {
        out.stayed_up = false;
        out.fall_time_s = t1;
      }
      if (keep_trace) {
        out.trace.push_back(
            {t1, ps.x_m, ps.theta_rad, ps.x_dot_m_s, ps.theta_dot_rad_s, v, v, x_ref, x_est});
      }
      if (plant.fallen()) break;
    }
  }
  out.saturation_fraction =
      n_samples > 0 ? static_cast<double>(saturated) / static_cast<double>(n_samples) : 0;
  const double x_ref_end = s.duration_s >= s.x_step_time_s ? s.x_step_m : 0;
  out.final_x_error_m =
      out.stayed_up ? plant.state().x_m - x_ref_end : std::numeric_limits<double>::quiet_NaN();
  return out;
}

}  // namespace

ClosedLoopResult simulate_closed_loop(const BalanceDesign& design, const RobotParams& plant_params,
                                      const SimulationParams& sim, const Scenario& scenario,
                                      const ClosedLoopOptions& options) {
  check_inputs(scenario, options);
  ClosedLoopResult result = run(design, plant_params, sim, scenario, options, true);
  // Settling time of the step alone: the same loop without disturbances.
  Scenario clean = scenario;
  clean.impulse_rad_s = 0;
  clean.theta_step_rad = 0;
  ClosedLoopResult step = run(design, plant_params, sim, clean, options, true);
  if (step.stayed_up && scenario.x_step_m != 0) {
    const double band = 0.02 * std::abs(scenario.x_step_m);
    double last_out = -1;
    for (const TraceRow& row : step.trace) {
      if (row.t_s < scenario.x_step_time_s) continue;
      if (std::abs(row.x_m - scenario.x_step_m) > band) last_out = row.t_s;
    }
    const double end = step.trace.empty() ? 0 : step.trace.back().t_s;
    if (last_out < end - 1e-9) {
      result.settling_time_s = std::max(0.0, last_out - scenario.x_step_time_s);
    }
  }
  return result;
}

ClosedLoopResult closed_loop_outcome(const BalanceDesign& design, const RobotParams& plant_params,
                                     const SimulationParams& sim, const Scenario& scenario,
                                     const ClosedLoopOptions& options) {
  check_inputs(scenario, options);
  return run(design, plant_params, sim, scenario, options, false);
}

TraceSummary summarise_trace(const std::vector<TraceRow>& rows) {
  TraceSummary out;
  for (const TraceRow& r : rows) {
    if (std::abs(r.theta_rad) >= kPi / 2 - 1e-6) {
      out.stayed_up = false;
      out.fall_time_s = r.t_s;
      break;
    }
    out.max_abs_theta_rad = std::max(out.max_abs_theta_rad, std::abs(r.theta_rad));
    out.max_abs_voltage_V =
        std::max({out.max_abs_voltage_V, std::abs(r.v_left_V), std::abs(r.v_right_V)});
  }
  if (!rows.empty()) out.duration_s = rows.back().t_s - rows.front().t_s;
  return out;
}

}  // namespace boram
