#include "core/synth.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "onboard/boram_servo.h"

namespace boram {
namespace {

double smoothstep(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * (3 - 2 * u);
}

}  // namespace

RobotParams with_added_mass(const RobotParams& robot, double mass_kg, double distance_m) {
  if (mass_kg <= 0) return robot;
  RobotParams out = robot;
  const double M = robot.body_mass_kg, l = robot.body_cg_distance_m;
  out.body_mass_kg = M + mass_kg;
  out.body_cg_distance_m = (M * l + mass_kg * distance_m) / out.body_mass_kg;
  const double lp = out.body_cg_distance_m;
  out.body_inertia_kgm2 = robot.body_inertia_kgm2 + M * (l - lp) * (l - lp) +
                          mass_kg * (distance_m - lp) * (distance_m - lp);
  return out;
}

double imu_tilt_rad(const ExperimentSpec& s, double t) {
  const double tau = t - s.still_s;
  if (tau <= 0) return 0;
  const double swing = std::max(s.duration_s - s.still_s, 1e-9);
  const double w1 = 2 * kPi / s.tilt_period_s, w2 = 2 * kPi / s.tilt_fast_period_s;
  // Phase: the integral of a rate blending from w1 to w2 over one slow period
  // around the middle of the swinging, so that theta stays smooth.
  const double mid = swing / 2, blend = s.tilt_period_s;
  const double a = mid - blend / 2;
  double phase;
  if (tau <= a) {
    phase = w1 * tau;
  } else {
    // Integrate numerically the blended rate from a to tau (smooth, cheap).
    const int n = 64;
    const double hb = (std::min(tau, a + blend) - a) / n;
    double acc = 0;
    for (int k = 0; k < n; ++k) {
      const double u = (static_cast<double>(k) + 0.5) * hb / blend;
      acc += (w1 + (w2 - w1) * smoothstep(u)) * hb;
    }
    phase = w1 * a + acc + (tau > a + blend ? w2 * (tau - a - blend) : 0);
  }
  // Amplitude fades in over the first slow period and out over the last.
  const double env =
      smoothstep(tau / s.tilt_period_s) * smoothstep((swing - tau) / s.tilt_period_s);
  return s.tilt_amplitude_rad * env * std::sin(phase);
}

SynthRun synthesize(const RobotParams& robot, const SimulationParams& sim,
                    const ExperimentSpec& spec, std::uint64_t seed,
                    const std::function<void(double t_s)>& progress) {
  if (!(spec.sample_rate_hz > 0) || !(spec.duration_s > 0)) {
    throw Error("experiment: sample_rate_hz and duration_s must be positive");
  }
  Apparatus apparatus;
  RobotParams body = robot;
  SimulationParams plant_sim = sim;
  if (spec.experiment == "drop-weight") {
    apparatus.kind = ApparatusKind::kDropWeight;
    apparatus.load_mass_kg = spec.load_mass_kg;
    apparatus.pulley_radius_m = spec.pulley_radius_m;
    apparatus.drop_m = spec.drop_m;
    apparatus.wheel = spec.drop_wheel;
  } else if (spec.experiment == "torque-speed" && spec.load_mass_kg > 0) {
    // A lift (experiments/lift.toml): the weight hangs on the string wound on
    // one wheel's rim so that positive duty winds it up. It rests on the floor
    // with the string taut until the first step, whose stall torque lifts it
    // at once; the string is long enough never to leave the rim.
    apparatus.kind = ApparatusKind::kDropWeight;
    apparatus.load_mass_kg = spec.load_mass_kg;
    apparatus.pulley_radius_m = spec.pulley_radius_m;
    apparatus.drop_m = 1e3;
    apparatus.wheel = spec.drop_wheel;
    apparatus.load_sign = -1;
  } else if (spec.experiment == "torque-speed" || spec.experiment == "validation" ||
             spec.experiment == "servo") {
    apparatus.kind = ApparatusKind::kClamped;  // both wheels driven, off the floor
  } else if (spec.experiment == "imu") {
    apparatus.kind = ApparatusKind::kBalance;  // standing on its wheels, moved by hand
  } else if (spec.experiment == "swing") {
    apparatus.kind = ApparatusKind::kSwing;  // held by the axle, wheels clamped
    body = with_added_mass(robot, spec.added_mass_kg, spec.added_mass_distance_m);
    // The IMU stays where it is on the body when the mass is added.
    if (plant_sim.sensors.imu_height_m < 0) {
      plant_sim.sensors.imu_height_m = robot.body_cg_distance_m;
    }
  } else {
    throw Error(
        "experiment '" + spec.experiment +
        "' cannot be synthesised (drop-weight, torque-speed, validation, imu, swing or servo)");
  }
  if (spec.experiment == "drop-weight" && spec.emf_divider_gain > 0) {
    plant_sim.sensors.emf_divider_gain = spec.emf_divider_gain;
    plant_sim.sensors.emf_wheel = spec.emf_wheel;
  }
  SynthRun run;
  SynthTruth& truth = run.truth;
  Plant plant(body, plant_sim, apparatus, seed);
  if (spec.experiment == "swing") {
    PlantState held;
    held.theta_rad = kPi + spec.deflection_rad;  // theta = pi hanging straight down
    plant.set_state(held);
    plant.reset_encoders();
    truth.swing_inertia_kgm2 = swing_inertia_kgm2(body);
    truth.swing_moment_kg_m = body.body_mass_kg * body.body_cg_distance_m;
    truth.max_abs_theta_rad = spec.deflection_rad;
  }
  std::mt19937_64 timing(seed ^ 0x9e3779b97f4a7c15ULL);
  std::normal_distribution<double> normal(0, 1);

  truth.experiment = spec.experiment;
  truth.seed = seed;
  truth.pwm_hz = spec.pwm_hz;
  const double K = robot.torque_constant_Nm_per_A, R = robot.resistance_ohm;
  if (spec.experiment == "drop-weight") {
    // Eqs. 23-25 solved for the accelerations the plant must show.
    const double mw = spec.load_mass_kg, rp = spec.pulley_radius_m, g = robot.gravity_m_s2;
    const double J = robot.motor_inertia_kgm2, tf = robot.friction_torque_Nm;
    truth.accel_rad_s2 = (mw * g * rp - tf) / (J + mw * rp * rp);
    truth.decel_rad_s2 = -tf / J;
    truth.tau_g_Nm = mw * rp * (g - rp * truth.accel_rad_s2);
    truth.wheel = spec.drop_wheel;
  }
  if (spec.experiment == "torque-speed" && spec.load_mass_kg > 0) truth.wheel = spec.drop_wheel;
  if (spec.experiment == "torque-speed") {
    double t = 0;
    for (double duty : spec.duties) {
      const double v = duty * robot.supply_V;
      truth.steps.push_back({duty, t, t + spec.step_s, -K * K / R, K * v / R});
      t += spec.step_s + spec.rest_s;
    }
  }
  if (spec.experiment == "validation") {
    if (spec.segment_s.size() != spec.duties.size()) {
      throw Error("experiment: a validation run needs one segment_s per duty");
    }
    // The boundaries are the running sums of segment_s, to the nanosecond
    // (so that 5.65 stays 5.65 rather than 5.6499999999999995).
    double t = 0;
    for (std::size_t i = 0; i < spec.duties.size(); ++i) {
      const double end = std::round((t + spec.segment_s[i]) * 1e9) / 1e9;
      truth.segments.push_back({spec.duties[i], t, end});
      t = end;
    }
  }
  truth.gyro_bias_start_rad_s = sim.sensors.gyro_bias_rad_s;

  auto command_at = [&](double t) {
    // Drop weight: the motor's leads unplugged (eqs. 23-25 assume no motor
    // torque); imu: the driver off.
    DriveInput in =
        spec.experiment == "drop-weight" ? DriveInput::disconnected() : DriveInput::coasting();
    in.pwm_hz = spec.pwm_hz;
    if (spec.experiment == "torque-speed") {
      in.motor[0].coast = in.motor[1].coast = false;  // brake between steps
      for (const SynthTorqueStep& s : truth.steps) {
        if (t >= s.start_s - 1e-12 && t < s.end_s - 1e-12) {
          in.motor[0].duty = in.motor[1].duty = s.duty;
        }
      }
    }
    if (spec.experiment == "validation") {
      // Braked at zero duty once the schedule has ended, as the firmware does.
      in.motor[0].coast = in.motor[1].coast = false;
      for (const SynthSegment& s : truth.segments) {
        if (t >= s.start_s - 1e-12 && t < s.end_s - 1e-12) {
          in.motor[0].duty = in.motor[1].duty = s.duty;
        }
      }
    }
    return in;
  };

  const double ts = 1 / spec.sample_rate_hz;
  const auto n =
      static_cast<std::int64_t>(std::floor(spec.duration_s * spec.sample_rate_hz + 1e-9));
  const double jitter_limit = 0.45 * ts;
  // When the sample of tick t_k is taken: late or early by the sample
  // jitter (within 0.45 of a period), never before the plant's time.
  auto sample_time = [&](double t_k, double now_s) {
    if (!(sim.sensors.sample_jitter_s > 0)) return t_k;
    const double t =
        t_k + std::clamp(sim.sensors.sample_jitter_s * normal(timing), -jitter_limit, jitter_limit);
    return std::max(t, now_s);
  };
  double now = 0;
  auto advance_to = [&](double target, const DriveInput& in) {
    const bool lift = spec.experiment == "torque-speed" && spec.load_mass_kg > 0;
    const bool released_later =
        spec.experiment == "drop-weight" || spec.experiment == "swing" || lift;
    // A lift's weight leaves the floor when the first step starts.
    const double release_s = spec.experiment == "swing" ? spec.hold_s
                             : lift                     ? truth.steps.front().start_s
                                                        : spec.release_s;
    if (released_later && !plant.state().weight_released && target >= release_s &&
        now <= release_s) {
      plant.step(release_s - now, in);
      now = release_s;
      plant.release_weight();
    }
    if (target > now) plant.step(target - now, in);
    now = std::max(now, target);
  };
  auto impose_imu_motion = [&](double t) {
    // Prescribed motion: the axle still, the body tilted by hand.
    const double h = 1e-4;
    const double th = imu_tilt_rad(spec, t);
    const double thp = imu_tilt_rad(spec, t + h), thm = imu_tilt_rad(spec, t - h);
    PlantState s = plant.state();
    s.x_m = s.x_dot_m_s = 0;
    s.theta_rad = th;
    s.theta_dot_rad_s = (thp - thm) / (2 * h);
    plant.impose_motion(s, 0, (thp - 2 * th + thm) / (h * h));
    truth.max_abs_theta_rad = std::max(truth.max_abs_theta_rad, std::abs(th));
  };
  if (spec.experiment == "servo") {
    // Closed loop: each motor's duty is the firmware's own loop
    // (onboard/boram_servo.c) on that wheel's encoder, computed when the sample
    // is taken and held until the next.
    const int cpr = sim.sensors.encoder_cpr;
    const bp_servo fw = firmware_servo(spec.controller, spec.step_rad, robot.supply_V, cpr);
    truth.servo_step_rad = firmware_step_rad(fw, cpr);
    bs_loop loops[2];
    bs_loop_reset(&loops[0]);
    bs_loop_reset(&loops[1]);
    DriveInput in = DriveInput::coasting();  // the driver off until the first sample
    in.pwm_hz = spec.pwm_hz;
    std::vector<double> t_true, theta[2];
    for (std::int64_t k = 0; k < n; ++k) {
      const double t_k = static_cast<double>(k) / spec.sample_rate_hz;
      const double sample_t = sample_time(t_k, now);
      advance_to(sample_t, in);
      const SensorReading r = plant.sense();
      for (int w = 0; w < 2; ++w) {
        // The firmware's counter is 16 bits: the loop sees it as it wraps.
        const auto counts = static_cast<std::int16_t>(r.encoder_counts[w] & 0xffff);
        const std::int16_t duty = bs_loop_step(&loops[w], &fw, counts);
        in.motor[w].coast = false;
        in.motor[w].duty = duty / 255.0;
        theta[w].push_back(plant.state().wheel_rad[w]);
      }
      t_true.push_back(sample_t);
      run.rows.push_back({t_k, k, r.encoder_counts[0], r.encoder_counts[1], in.motor[0].duty,
                          in.motor[1].duty, r.accel_x, r.accel_y, r.gyro, r.emf_adc});
      truth.gyro_bias_end_rad_s = r.gyro_bias_rad_s;
    }
    for (int w = 0; w < 2; ++w) {
      truth.servo_wheel[w] = step_metrics(t_true, theta[w], truth.servo_step_rad);
    }
    return run;
  }
  for (std::int64_t k = 0; k < n; ++k) {
    const double t_k = static_cast<double>(k) / spec.sample_rate_hz;
    if (progress && k > 0 && k % 10000 == 0) progress(t_k);
    const DriveInput before = command_at(std::max(t_k - ts, 0.0));
    const DriveInput in = command_at(t_k);
    const double sample_t = sample_time(t_k, now);
    // The command changes at t_k; the sensors are read at sample_t.
    advance_to(std::min(t_k, sample_t), before);
    SensorReading r;
    if (sample_t < t_k) {
      if (spec.experiment == "imu") impose_imu_motion(sample_t);
      r = plant.sense();
      advance_to(t_k, before);
    } else {
      advance_to(sample_t, in);
      if (spec.experiment == "imu") impose_imu_motion(sample_t);
      r = plant.sense();
    }
    run.rows.push_back({t_k, k, r.encoder_counts[0], r.encoder_counts[1], in.motor[0].duty,
                        in.motor[1].duty, r.accel_x, r.accel_y, r.gyro, r.emf_adc});
    truth.gyro_bias_end_rad_s = r.gyro_bias_rad_s;
  }
  truth.release_time_s = plant.state().release_time_s;
  truth.detach_time_s = plant.state().detach_time_s;
  return run;
}

}  // namespace boram
