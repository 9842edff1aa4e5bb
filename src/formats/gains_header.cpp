#include "formats/gains_header.hpp"

#include <fmt/format.h>

#include <string_view>

#include "formats/header_text.hpp"

namespace boram {
namespace {

// 2: the attitude filter's constants (BORAM_KALMAN_*).
// 3: the drive's inverse (BORAM_DRIVE_*).
// 4: the encoder's counts per revolution (BORAM_ENCODER_CPR).
// 5: the IMU's sensitivities and zeros (BORAM_ACCEL_*, BORAM_GYRO_*), each
//    motor's polarity (BORAM_MOTOR_*_POLARITY), integral action and the
//    actuation delay designed for (BORAM_K_X_INTEGRAL, BORAM_K_U_PREV,
//    BORAM_DESIGN_LATENCY_S).
constexpr int kHeaderVersion = 5;

// Only with per-wheel laws, so that every other header keeps its hash.
std::string per_wheel_inputs(const HeaderDrive& d) {
  if (!d.per_wheel) return {};
  std::string out;
  for (std::size_t w = 0; w < 2; ++w) {
    const DriveInverse& inv = d.wheel_inverse[w];
    out +=
        fmt::format("inverse.{}={:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n",
                    w == 0 ? "left" : "right", inv.forward.offset_duty, inv.forward.duty_per_volt,
                    inv.backward.offset_duty, inv.backward.duty_per_volt, d.gain_scale[w]);
  }
  return out;
}

// The mechanics the model was built in, and how J was split (core/robot.hpp);
// nothing for the paper's mechanics with no wheel inertia given (the inputs,
// and so the hash, of every header made before the choice existed).
bool default_mechanics(const RobotParams& p) {
  return p.mechanics == BalanceMechanics::kPaper && p.wheel_inertia_kgm2 < 0;
}

std::string mechanics_inputs(const RobotParams& p) {
  if (default_mechanics(p)) return "";
  const InertiaSplit split = inertia_split(p);
  return fmt::format("mechanics={}\nwheel.inertia_kgm2={:.17g}\ndrive.inertia_kgm2={:.17g}\n",
                     to_string(p.mechanics), split.wheel_kgm2, split.drive_kgm2);
}

std::string canonical_inputs(const RobotParams& p, double ts_s, const LqrWeights& w,
                             const KalmanTuning& k, const HeaderDrive& d,
                             const HeaderSensors& sensors) {
  const DriveInverse& inv = d.inverse;
  return fmt::format(
             "boram-gains-header/{}\n"
             "body.mass_kg={:.17g}\nbody.inertia_kgm2={:.17g}\nbody.cg_distance_m={:.17g}\n"
             "wheel.mass_kg={:.17g}\nwheel.radius_m={:.17g}\n"
             "motor.torque_constant_Nm_per_A={:.17g}\nmotor.resistance_ohm={:.17g}\n"
             "motor.inertia_kgm2={:.17g}\nmotor.friction_torque_Nm={:.17g}\n"
             "drive.supply_V={:.17g}\ndrive.supply_min_V={:.17g}\ndrive.pwm_hz={:.17g}\n"
             "environment.gravity_m_s2={:.17g}\n"
             "ts_s={:.17g}\nq={:.17g},{:.17g},{:.17g},{:.17g}\nr={:.17g}\n"
             "kalman.q_angle={:.17g}\nkalman.q_gyro={:.17g}\nkalman.r_angle={:.17g}\n",
             kHeaderVersion, p.body_mass_kg, p.body_inertia_kgm2, p.body_cg_distance_m,
             p.wheel_mass_kg, p.wheel_radius_m, p.torque_constant_Nm_per_A, p.resistance_ohm,
             p.motor_inertia_kgm2, p.friction_torque_Nm, p.supply_V, assumed_supply_V(p), p.pwm_hz,
             p.gravity_m_s2, ts_s, w.q(0), w.q(1), w.q(2), w.q(3), w.r, k.q_angle_rad2_per_s,
             k.q_gyro_rad2_per_s3, k.r_angle_rad2) +
         fmt::format(
             "drive_model.structure={}\ndrive_model.from_files={}\n"
             "drive_model.driver_drop_V={:.17g}\ndrive_model.diode_drop_V={:.17g}\n"
             "drive_model.inductance_H={:.17g}\n"
             "inverse.forward={:.17g},{:.17g}\ninverse.backward={:.17g},{:.17g}\n"
             "inverse.threshold_V={:.17g}\n",
             d.structure, d.from_files ? 1 : 0, d.drive.driver_drop_V, d.drive.diode_drop_V,
             d.drive.inductance_H, inv.forward.offset_duty, inv.forward.duty_per_volt,
             inv.backward.offset_duty, inv.backward.duty_per_volt, inv.threshold_V) +
         per_wheel_inputs(d) + fmt::format("sensors.encoder_cpr={}\n", sensors.encoder_cpr) +
         fmt::format(
             "sensors.accel={:.17g},{:.17g}\nsensors.gyro={:.17g},{:.17g}\n"
             "sensors.motor_polarity={},{}\n",
             sensors.accel_sensitivity_V_per_g, sensors.accel_zero_V,
             sensors.gyro_sensitivity_V_per_deg_s, sensors.gyro_null_V, sensors.motor_polarity[0],
             sensors.motor_polarity[1]) +
         fmt::format("q_integral={:.17g}\nlatency_s={:.17g}\n", w.q_integral, w.latency_s) +
         mechanics_inputs(p);
}

}  // namespace

HeaderDrive ideal_header_drive(double supply_V) {
  HeaderDrive d;
  d.drive.ideal = true;
  d.inverse = drive_inverse(d.drive, supply_V);
  d.wheel_inverse = {d.inverse, d.inverse};
  return d;
}

std::string gains_input_hash(const RobotParams& p, double ts_s, const LqrWeights& w,
                             const KalmanTuning& kalman, const HeaderDrive& drive,
                             const HeaderSensors& sensors) {
  return fnv1a_hex(canonical_inputs(p, ts_s, w, kalman, drive, sensors));
}

std::string gains_header(const RobotParams& p, const BalanceDesign& d, const std::string& sources,
                         const KalmanTuning& kalman, const HeaderDrive& drive,
                         const HeaderSensors& sensors) {
  const LqrWeights& w = d.weights;
  std::string out;
  auto add = [&out](std::string_view s) { out.append(s); };
  add("// Generated by `boram gains`: do not edit. Regenerate it from the parameter files\n");
  add("// and check it with `boram gains PARAMS... --check THIS_FILE`.\n");
  add(fmt::format("// Parameter files: {}\n", sources));
  add("//\n// Inputs (SI units):\n");
  add(fmt::format("//   body:   M = {} kg, I = {} kg m^2, l = {} m\n", p.body_mass_kg,
                  p.body_inertia_kgm2, p.body_cg_distance_m));
  add(fmt::format("//   wheel:  m = {} kg, r = {} m\n", p.wheel_mass_kg, p.wheel_radius_m));
  add(fmt::format("//   motor:  K = {} N m/A, R = {} ohm, J = {} kg m^2, tau_f = {} N m\n",
                  p.torque_constant_Nm_per_A, p.resistance_ohm, p.motor_inertia_kgm2,
                  p.friction_torque_Nm));
  add(fmt::format("//   drive:  supply = {} V, PWM = {} Hz; g = {} m/s^2\n", p.supply_V, p.pwm_hz,
                  p.gravity_m_s2));
  add(
      fmt::format("//   the saturation and the drive's inverse assume {:.4g} V, the geometric\n"
                  "//   middle of the supply's range down to drive.supply_min_V\n",
                  assumed_supply_V(p)));
  const InertiaSplit split = inertia_split(p);
  if (!default_mechanics(p))
    add(fmt::format(
        "//   mechanics: {}: J_w = {:.6g} kg m^2 turns with each wheel ({}), J_d = {:.6g} kg m^2 "
        "with its drive, relative to the body\n",
        to_string(p.mechanics), split.wheel_kgm2,
        split.wheel_from_file                     ? "wheel.inertia_kgm2"
        : p.mechanics == BalanceMechanics::kPaper ? "the whole of J, the paper's eqs. 18-19"
                                                  : "a uniform disc, m r^2 / 2",
        split.drive_kgm2));
  add(fmt::format("//   sensors: encoder {} counts per wheel revolution{}\n", sensors.encoder_cpr,
                  sensors.encoder_cpr_from_files
                      ? ""
                      : " (the paper's: sensors.encoder_cpr is not in the parameter files)"));
  add(fmt::format(
      "//            accelerometers {} V/g, zero {} V; gyro {} V/(deg/s), null {} V\n"
      "//            motor polarity: left {:+d}, right {:+d}\n",
      sensors.accel_sensitivity_V_per_g, sensors.accel_zero_V, sensors.gyro_sensitivity_V_per_deg_s,
      sensors.gyro_null_V, sensors.motor_polarity[0], sensors.motor_polarity[1]));
  if (!sensors.defaulted.empty()) {
    add(fmt::format("//            (the paper's, not in the parameter files: {})\n",
                    fmt::join(sensors.defaulted, ", ")));
  }
  add(fmt::format("//   LQR:    Ts = {} s, Q = diag({}, {}, {}, {}), R = {}\n", d.ts_s, w.q(0),
                  w.q(1), w.q(2), w.q(3), w.r));
  add(fmt::format("//           integral action: {}; actuation delay designed for: {}\n",
                  d.integral ? fmt::format("weight {} on xi", w.q_integral) : std::string("off"),
                  w.latency_s > 0 ? fmt::format("{} s", w.latency_s) : std::string("none")));
  add(fmt::format("//   Kalman: Q_angle = {} rad^2/s, Q_gyro = {} rad^2/s^3, R_angle = {} rad^2\n",
                  kalman.q_angle_rad2_per_s, kalman.q_gyro_rad2_per_s3, kalman.r_angle_rad2));
  if (drive.from_files) {
    add(
        fmt::format("//   Drive:  [drive_model] structure = {}, V_drop = {} V{}, V_diode = {} V, "
                    "L = {} H\n",
                    drive.structure, drive.drive.driver_drop_V,
                    drive.drive.drop_asymmetry_V == 0
                        ? std::string()
                        : fmt::format(" (forward - backward {} V)", drive.drive.drop_asymmetry_V),
                    drive.drive.diode_drop_V, drive.drive.inductance_H));
  } else {
    add("//   Drive:  no [drive_model]: the paper's ideal drive, v = duty * supply\n");
  }
  add("//\n// Control law (BoRam paper, section 8.2): v = -K x + Nbar x_ref, with the state\n");
  add("// x = [x_m, theta_rad, x_dot_m_s, theta_dot_rad_s] (wheel travel, body tilt,\n");
  add("// their rates) and v the voltage on both motors, saturated to +-BORAM_SUPPLY_V;\n");
  add("// and - K_X_INTEGRAL xi (xi: the integral of x_m - x_ref, m s, not integrated\n");
  add("// while v is saturated, 0 when balancing begins) - K_U_PREV v_prev (the previous\n");
  add("// period's v).\n");
  add(fmt::format("// Closed-loop poles (z, at Ts):"));
  for (const auto& z : d.closed_loop_poles) add(fmt::format(" {:.6g}{:+.6g}i", z.real(), z.imag()));
  add("\n\n#ifndef BORAM_GAINS_H\n#define BORAM_GAINS_H\n\n");
  add(fmt::format("#define BORAM_GAINS_HEADER_VERSION {}\n", kHeaderVersion));
  add(fmt::format("#define BORAM_GAINS_INPUT_HASH \"{}\"\n\n",
                  gains_input_hash(p, d.ts_s, d.weights, kalman, drive, sensors)));
  add(fmt::format("#define BORAM_TS_S {}\n", float_literal(d.ts_s)));
  add(fmt::format("#define BORAM_TS_US {}L\n", static_cast<long>(d.ts_s * 1e6 + 0.5)));
  add(fmt::format("#define BORAM_SUPPLY_V {}\n", float_literal(assumed_supply_V(p))));
  add(fmt::format("#define BORAM_PWM_HZ {}L\n", static_cast<long>(p.pwm_hz + 0.5)));
  add(fmt::format("#define BORAM_WHEEL_RADIUS_M {}\n", float_literal(p.wheel_radius_m)));
  add(fmt::format("#define BORAM_ENCODER_CPR {}L  // counts per wheel revolution\n",
                  sensors.encoder_cpr));
  add(fmt::format("#define BORAM_ACCEL_V_PER_G {}\n",
                  float_literal(sensors.accel_sensitivity_V_per_g)));
  add(fmt::format("#define BORAM_ACCEL_ZERO_V {}\n", float_literal(sensors.accel_zero_V)));
  add(fmt::format("#define BORAM_GYRO_V_PER_DEG_S {}\n",
                  float_literal(sensors.gyro_sensitivity_V_per_deg_s)));
  add(fmt::format("#define BORAM_GYRO_NULL_V {}\n", float_literal(sensors.gyro_null_V)));
  add(fmt::format(
      "#define BORAM_MOTOR_LEFT_POLARITY {}  // -1: leads reversed against its encoder\n",
      sensors.motor_polarity[0]));
  add(fmt::format("#define BORAM_MOTOR_RIGHT_POLARITY {}\n\n", sensors.motor_polarity[1]));
  add("// Gains, in the state order above: V/m, V/rad, V s/m, V s/rad.\n");
  add(fmt::format("#define BORAM_K_X {}\n", float_literal(d.K(0))));
  add(fmt::format("#define BORAM_K_THETA {}\n", float_literal(d.K(1))));
  add(fmt::format("#define BORAM_K_X_DOT {}\n", float_literal(d.K(2))));
  add(fmt::format("#define BORAM_K_THETA_DOT {}\n", float_literal(d.K(3))));
  add(fmt::format("#define BORAM_NBAR {}  // V/m\n", float_literal(d.Nbar)));
  add(fmt::format("#define BORAM_K_X_INTEGRAL {}  // V/(m s), 0: no integral action\n",
                  float_literal(d.K_integral)));
  add(fmt::format("#define BORAM_K_U_PREV {}  // V/V, on the previous period's command\n",
                  float_literal(d.K_u)));
  add(fmt::format("#define BORAM_DESIGN_LATENCY_S {}  // s, sample to actuation designed for\n\n",
                  float_literal(w.latency_s)));
  add("// The attitude filter (src/onboard/boram_kalman.h, the paper's section 5.3):\n");
  add("// process noise densities and the accelerometer angle's variance.\n");
  add(fmt::format("#define BORAM_KALMAN_Q_ANGLE {}  // rad^2/s\n",
                  float_literal(kalman.q_angle_rad2_per_s)));
  add(fmt::format("#define BORAM_KALMAN_Q_GYRO {}  // rad^2/s^3\n",
                  float_literal(kalman.q_gyro_rad2_per_s3)));
  add(fmt::format("#define BORAM_KALMAN_R_ANGLE {}  // rad^2\n\n",
                  float_literal(kalman.r_angle_rad2)));
  const DriveInverse& inv = drive.inverse;
  add("// The drive's inverse (docs/drive-model.md, \"The inverse in the firmware\"): each\n");
  add("// motor's duty for the voltage v is sign(v) (OFFSET_DUTY + |v| DUTY_PER_V) per\n");
  add("// direction (FORWARD: v > 0), clamped to +-1, and 0 (the brake) when\n");
  add("// |v| <= BORAM_DRIVE_THRESHOLD_V.\n// ");
  if (drive.from_files) {
    add(inv.exact_at_rest_only
            ? "The drive has no inductance: the law is exact at rest.\n"
            : "Exact in continuous conduction: v = d (V_on + V_off) - V_off inverted.\n");
    if (drive.per_wheel) {
      add(fmt::format(
          "// Each wheel's own drive ([drive_model.left], [drive_model.right]), its gain\n"
          "// scaled by {:.6g} (left) and {:.6g} (right) to the design model's torque per\n"
          "// volt (K/R of [motor]).\n",
          drive.gain_scale[0], drive.gain_scale[1]));
    } else {
      add("// One wheel was fitted: the left and right constants are the same.\n");
    }
  } else {
    add("The ideal drive's: offset 0, gain 1 / BORAM_SUPPLY_V.\n");
  }
  for (std::size_t side = 0; side < 2; ++side) {
    const char* wheel = side == 0 ? "LEFT" : "RIGHT";
    const DriveInverse& wheel_law = drive.wheel_inverse[side];
    for (int dir = 0; dir < 2; ++dir) {
      const DriveInverseDirection& law = dir == 0 ? wheel_law.forward : wheel_law.backward;
      const char* name = dir == 0 ? "FORWARD" : "BACKWARD";
      add(fmt::format("#define BORAM_DRIVE_{}_{}_OFFSET_DUTY {}\n", wheel, name,
                      float_literal(law.offset_duty)));
      add(fmt::format("#define BORAM_DRIVE_{}_{}_DUTY_PER_V {}\n", wheel, name,
                      float_literal(law.duty_per_volt)));
    }
  }
  add(fmt::format("#define BORAM_DRIVE_THRESHOLD_V {}\n\n", float_literal(inv.threshold_V)));
  add("#endif  // BORAM_GAINS_H\n");
  return out;
}

std::string gains_header_staleness(const std::string& existing, const std::string& expected) {
  return header_staleness(existing, expected, "BORAM_GAINS_INPUT_HASH", "gains header");
}

}  // namespace boram
