// The simulated robot: nonlinear rigid-body dynamics of the body and wheels
// (the BoRam paper's eqs. 7-13 without the small-angle approximation), the
// motors and their L293D driver (eq. 26 by default; enable-pin PWM with fast
// decay and inductance when asked), the bench apparatus (clamped body, drop
// weight) and the sensors (quadrature encoders, ADXL203 and ADXRS300 through
// the 10-bit ADC). Pure computation; docs/simulation.md derives every equation.
//
// One Plant serves three users: synthetic logs (`boram synth`), the closed
// loop of `boram simulate`, and the simulated rig (`boram-simrig`). The
// apparatus is chosen at construction; a user then alternates
//   plant.step(dt_s, input);        // hold the drive input for dt_s
//   SensorReading s = plant.sense();
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <random>

#include "core/balance_mechanics.hpp"
#include "core/constants.hpp"
#include "core/drive_model.hpp"
#include "core/robot.hpp"

namespace boram {

// How the L293D drives each motor. The defaults are the ideal average model
// of the paper (v = duty * supply_V into eq. 26), so that fits give back the
// parameter file's J, tau_f, K and R exactly. Keys of the [simulation] table
// are named in the comments.
// The H-bridge chip. The L293D's bipolar outputs drop a roughly constant
// voltage (driver_drop_V) and the PWM on its enables switches the outputs off
// (fast decay through the clamp diodes, or slow with pwm_decay = "slow"). The
// TB6612FNG's MOSFET outputs drop their on-resistance times the current
// (driver_on_resistance_ohm, upper + lower switch), and its PWM-low is a
// short brake through the two low-side switches: slow decay, the current free
// to reverse, no diode in its path. STBY low (coast) leaves only the body
// diodes, as the L293D's clamp diodes (diode_drop_V).
enum class BridgeChip { kL293d, kTb6612 };

struct DriveModel {
  bool switching = false;                // simulation.pwm_switching: simulate each PWM period
  BridgeChip chip = BridgeChip::kL293d;  // simulation.driver = "l293d" | "tb6612"
  double on_resistance_ohm = 0;  // simulation.driver_on_resistance_ohm (both switches in series)
  bool slow_decay = false;       // simulation.pwm_decay = "slow" (default "fast", enable-pin PWM)
  double inductance_H = 0;       // simulation.inductance_H (switching only)
  double driver_drop_V = 0;      // simulation.driver_drop_V: source + sink saturation
  double diode_drop_V = 0.7;     // simulation.diode_drop_V: each clamp diode (switching)
  // simulation.driver_drop_asymmetry_V: forward drop minus backward drop
  // (each direction conducts through its own pair of outputs); each
  // direction's drop is driver_drop_V +- drop_asymmetry_V / 2.
  double drop_asymmetry_V = 0;
  // simulation.brake = "sink-diode": the L293D's brake as its outputs are
  // (both low: the braking current flows into one output's sink transistor
  // and out through the other's lower clamp diode), so that it stops below
  // a back-emf of diode_drop_V + driver_drop_V / 2 (V_F + V_CE(sat) of one
  // sink). "short" (the default): the motor shorted, the paper's brake. The
  // TB6612FNG's brake is a short through its low-side switches either way.
  bool sink_diode_brake = false;
  // simulation.battery_resistance_ohm: the battery's internal resistance
  // R_b. The drivers see V_s = supply_V - R_b J, J the current the battery
  // delivers (both motors): a motor's current while its outputs conduct in
  // the on-time, minus what a fast-decay off-time or a coasting motor's
  // clamp diodes return into the supply. No capacitor across the supply: V_s
  // follows J within the PWM period (docs/simulation.md, "Supply, driver
  // and gear losses"). 0: a stiff supply, the plant as without the key.
  double battery_resistance_ohm = 0;
  // simulation.driver_drop_ohm: the L293D's saturation drop rising with the
  // current, a resistance in series with a conducting pair of outputs (the
  // drop driver_drop_V + driver_drop_ohm |i|), half of it where one output
  // conducts (slow decay's recirculation, the sink-diode brake).
  double driver_drop_ohm = 0;
  double viscous_friction_Nm_s_per_rad = 0;  // simulation.viscous_friction_Nm_s_per_rad
  // simulation.breakaway_friction_ratio (>= 1) and stribeck_speed_rad_s
  // (> 0): the Coulomb friction raised near standstill (Stribeck),
  //   tau_f (1 + (ratio - 1) exp(-(w / w_st)^2)) tanh(w / w_s);
  // ratio 1: none, the plant as without the key.
  double breakaway_friction_ratio = 1;
  double stribeck_speed_rad_s = 0.1;
  double voltage_limit_V = 0;              // simulation.voltage_limit_V (0: supply_V)
  double friction_smoothing_rad_s = 1e-3;  // simulation.friction_smoothing_rad_s
  // The averaged H-bridge (when not switching): each motor's torque is K
  // times the mean current of the L293D's periodic steady state
  // (hbridge_mean_current_A with `hbridge`, core/drive_model.hpp) at its duty
  // and back-emf, instead of eq. 26 with v = duty * (supply_V - driver_drop_V).
  // `boram simulate` sets it from the parameter files' [drive_model].
  bool averaged_hbridge = false;
  HBridge hbridge;
};

// Sensor constants: docs/kalman.md (ADXL203 1000 mV/g, ADXRS300
// 5 mV/(deg/s), both 2.5 V at zero, on a 5 V 10-bit ADC).
struct SensorModel {
  int encoder_cpr = 128;         // simulation.encoder_cpr: counts per wheel turn
  double encoder_phase = 0.5;    // simulation.encoder_phase: start, in counts past an edge
  double adc_reference_V = 5.0;  // simulation.adc_reference_V
  double accel_sensitivity_V_per_g = 1.0;  // simulation.accel_sensitivity_V_per_g
  double accel_zero_V = 2.5;               // simulation.accel_zero_V
  double accel_noise_V = 0;                // simulation.accel_noise_V (standard deviation)
  double gyro_sensitivity_V_per_rad_s =
      0.005 * 180 / kPi;                        // simulation.gyro_sensitivity_V_per_deg_s
  double gyro_null_V = 2.5;                     // simulation.gyro_null_V
  double gyro_noise_V = 0;                      // simulation.gyro_noise_V (standard deviation)
  double gyro_bias_rad_s = 0;                   // simulation.gyro_bias_rad_s (initial)
  double gyro_bias_drift_rad_s_per_sqrt_s = 0;  // simulation.gyro_bias_drift_rad_s_per_sqrt_s
  double imu_height_m = -1;                     // simulation.imu_height_m (< 0: at the CG, l)
  // simulation.imu_tilt_rad: the IMU mounted turned by this from the body's
  // axis (the board not square to the body): the accelerometers read the
  // tilt plus it; the gyro, about the same axis, is unchanged.
  double imu_tilt_rad = 0;
  // simulation.accel_bandwidth_hz: the accelerometers' output low-pass (the
  // ADXL203's filter capacitors: f = 5 uF / C Hz, 50 Hz with the 0.1 uF of
  // the paper's breakout board); 0: none, the specific force as it is now.
  double accel_bandwidth_hz = 0;
  double sample_jitter_s = 0;  // simulation.sample_jitter_s (used by samplers)
  // The back-emf channel of a drop-weight run (docs/drop-weight.md, "Measuring
  // K from the back-emf"): one motor's leads across a divider into A5,
  //   V_A5 = emf_bias_V (1 - g) + g e,  e = K w_enc,  g = emf_divider_gain,
  // seen through the divider's RC low-pass (time constant emf_filter_tau_s =
  // C R1 R2 / (R1 + R2)). g = 0: no such channel (the experiment file's
  // `emf_divider_gain` turns it on).
  double emf_divider_gain = 0;
  int emf_wheel = 1;                  // 0 left, 1 right
  double emf_bias_V = 2.5;            // simulation.emf_bias_V: the bias end of R2
  double emf_filter_tau_s = 8.27e-3;  // simulation.emf_filter_tau_s (910k || 91k, 100 nF)
  double emf_noise_V = 0;             // simulation.emf_noise_V (standard deviation at A5)
};

// Where one wheel's motor or driver channel differs from the robot's [motor]
// and the drive model above (no two motors or L293D channels are alike):
// keys simulation.left.* and simulation.right.*; an unset field keeps the
// common value. With `averaged_hbridge` the drops also replace the hbridge's.
struct WheelDifference {
  std::optional<double> torque_constant_Nm_per_A;  // simulation.<wheel>.torque_constant_Nm_per_A
  std::optional<double> resistance_ohm;            // simulation.<wheel>.resistance_ohm
  std::optional<double> driver_drop_V;             // simulation.<wheel>.driver_drop_V
  std::optional<double> diode_drop_V;              // simulation.<wheel>.diode_drop_V
  std::optional<double> drop_asymmetry_V;          // simulation.<wheel>.driver_drop_asymmetry_V
};

struct SimulationParams {
  DriveModel drive;
  std::array<WheelDifference, 2> wheel{};  // left, right
  SensorModel sensors;
  double step_s = 1e-4;  // simulation.step_s: longest integration step
  // simulation.motor_left_polarity, motor_right_polarity: -1 for a motor
  // wired the other way round at the driver (a positive duty turns its wheel
  // the way its encoder counts down). The plant itself is always as wired;
  // the board between the firmware and the plant applies it (boram-simrig).
  std::array<int, 2> motor_polarity{1, 1};
  // simulation.backlash_rad: the gear train's total free play between each
  // drive's output and its wheel, measured at the wheel, in [0, 0.2) rad (a
  // Lego train has 1-2 degrees). 0: none, the drive rigid on the wheel (the
  // plant exactly as without the key). Balance apparatus only (the bench's
  // ignore it): the drive, J - J_w, becomes its own degree of freedom, meeting
  // the wheel through a stiff, lightly damped gear contact once the gap is
  // taken up (docs/simulation.md, "Backlash").
  double backlash_rad = 0;
  // simulation.backlash_damping_ratio: the contact's damping c = 2 zeta
  // sqrt(k J_d), as a ratio zeta of the drive's own contact mode (>= 0).
  double backlash_damping_ratio = 0.3;
  // simulation.gear_efficiency, in (0, 1]: the gear train between the rotor
  // side (J - J_w, the motor's torque and friction) and the wheel (J_w, the
  // drop weight) passes eta of the torque it transmits when the rotor side
  // drives, and asks 1 / eta of it when the wheel side drives (the loss
  // always against the power's flow; docs/simulation.md, "Gear
  // efficiency"). 1: lossless, the plant as without the key. The bench
  // apparatus (clamped, drop weight) only: the balance and swing apparatus
  // refuse an efficiency below 1.
  double gear_efficiency = 1;
};

enum class ApparatusKind {
  kClamped,     // body held upright, wheels turn freely (torque-speed, bench)
  kDropWeight,  // clamped, and a weight on a string wound on one wheel's rim
  kBalance,     // standing on the floor, free to tilt and roll
  // Swing test (docs/swing.md): held by the axle, the wheels clamped to the
  // holder, the body hanging below the axle (theta = pi straight down) and
  // swinging about it; held still until release_weight(), then free.
  kSwing,
};

struct Apparatus {
  ApparatusKind kind = ApparatusKind::kClamped;
  // Drop weight (eqs. 23-25): the string leaves the rim after `drop_m`.
  double load_mass_kg = 0;
  double pulley_radius_m = 0;
  double drop_m = 0;
  int wheel = 0;  // 0 left, 1 right
  // A drag on the string while it pulls, in N, the same for any weight: a
  // pulley's bearing, the string rubbing on the table's edge. It opposes the
  // string's motion (smoothed as the friction is) and ends with the detach.
  // 0: the paper's eqs. 23-24. Not a [simulation] key: the rig's, for tests
  // of what two drop-weight masses can show (docs/drop-weight.md).
  double pull_drag_N = 0;
  // Which way the weight pulls the wheel: +1 forward (a drop-weight run, the
  // weight falls as the wheel turns forward), -1 backward (a lift run, the
  // motor winds the string up at positive duty). weight_drop_m is measured
  // downwards either way, so a lift's is negative and never reaches drop_m.
  double load_sign = 1;
};

// One motor's drive for a step: signed duty in [-1, 1] (sign: the direction
// pins; magnitude: the enable pin's PWM duty). `coast`: enable held low, the
// outputs are off and the motor is open (no current but through the clamp
// diodes, which conduct once the back-emf exceeds supply_V plus two diode
// drops). A duty of 0 without coast brakes: both outputs low, the motor
// short-circuited (v = 0 in eq. 26). `disconnected`: the motor's leads are
// unplugged from the driver (no current at all; the drop-weight runs).
struct MotorCommand {
  double duty = 0;
  bool coast = false;
  bool disconnected = false;
};

struct DriveInput {
  std::array<MotorCommand, 2> motor{};  // left, right
  double pwm_hz = 0;                    // 0: the parameter file's drive.pwm_hz
  static DriveInput duties(double left, double right) {
    DriveInput in;
    in.motor[0].duty = left;
    in.motor[1].duty = right;
    return in;
  }
  static DriveInput coasting() {
    DriveInput in;
    in.motor[0].coast = in.motor[1].coast = true;
    return in;
  }
  static DriveInput disconnected() {
    DriveInput in;
    in.motor[0].disconnected = in.motor[1].disconnected = true;
    return in;
  }
};

struct PlantState {
  double t_s = 0;
  // Balance: wheel travel and body tilt (eqs. 11-13), and their rates. Zero
  // on the bench.
  double x_m = 0, theta_rad = 0, x_dot_m_s = 0, theta_dot_rad_s = 0;
  // Each wheel's angle relative to the body (what its encoder sees) and its
  // rate w_enc = w - theta_dot (eq. 22).
  std::array<double, 2> wheel_rad{}, wheel_rate_rad_s{};
  // Each drive's output angle and rate relative to the body (measured at the
  // wheel: the rotor's through the gear ratio), the rate its back-emf and
  // friction see. The wheel's without backlash; with it (balance), the drive
  // is free within the gap (both sides alike).
  std::array<double, 2> drive_rad{}, drive_rate_rad_s{};
  std::array<double, 2>
      current_A{};  // motor currents (eq. 6; with switching the inductor's current)
  // Drop weight (and, weight_released, the swing test's body let go).
  bool weight_released = false, weight_detached = false;
  double weight_drop_m = 0;
  double release_time_s = -1, detach_time_s = -1;
  // Energy ledger, integrated with the state: work done on the wheels (relative
  // to the body) by the motors and by friction. With backlash, on the drives
  // (at their rate), and the friction's includes the gear contact's damping.
  double motor_work_J = 0, friction_work_J = 0;
};

struct SensorReading {
  double t_s = 0;
  std::array<std::int64_t, 2> encoder_counts{};  // cumulative, signed
  int accel_x = 0, accel_y = 0, gyro = 0;        // 10-bit ADC counts (A1, A2, A3)
  int reference = 0;                             // the 2.5 V reference (A0)
  int emf_adc = -1;            // A5, 10-bit counts: the back-emf channel (-1 when off)
  double gyro_bias_rad_s = 0;  // the true bias at this sample
  // The same specific force and body rate in physical units, without noise,
  // bias or quantisation, for a digital IMU's model (simrig/mpu6050_model).
  double accel_x_g = 0, accel_y_g = 0, body_rate_rad_s = 0;
};

// The quadrature channels (A, B) of an encoder at `count`: the Gray sequence
// 00, 10, 11, 01 repeating, one count per edge.
std::array<bool, 2> quadrature_channels(std::int64_t count);

// Accelerations of eqs. 11-13 without linearisation for the balance
// apparatus, in the mechanics p.mechanics names: core/balance_mechanics.hpp
// (the drive's inertia turning with the body), with T the sum of the torques
// the wheels receive from the body (motor minus friction), psi = theta +
// cg_offset_rad, and the ground rising by slope_rad ahead.
struct BalanceAccel {
  double x_ddot_m_s2 = 0, theta_ddot_rad_s2 = 0;
};
BalanceAccel balance_accelerations(const RobotParams& p, double theta_rad, double theta_dot_rad_s,
                                   double wheel_torque_sum_Nm, double cg_offset_rad = 0,
                                   double slope_rad = 0);

// The swing test's pendulum inertia about the axle: the body's I + M l^2
// (parallel axes) plus what turns relative to the body in both drives,
// 2 J_d = 2 (J - J_w) (inertia_split; J_w the wheel's, m r^2 / 2 unless the
// file gives wheel.inertia_kgm2): with the wheels clamped the rotor still
// turns against the body. Physical whatever p.mechanics says.
double swing_drive_inertia_kgm2(const RobotParams& p);
double swing_inertia_kgm2(const RobotParams& p);

// Eq. 26 with eq. 6 (no inductance): tau = (K/R) v - (K^2/R) w_enc.
double average_motor_torque_Nm(const RobotParams& p, double v, double w_enc_rad_s);

// What the motor terminals are connected to during a stretch of a PWM period.
enum class Connection {
  kSource,       // an output pair on: terminal voltage v_source (any current direction)
  kOpen,         // outputs off: current only through the clamp diodes, against clamp_V
  kRecirculate,  // slow decay: one output on, the current circulates against clamp_V
};

// Advances the motor current i_A over `h_s` with the back-emf e_V held
// constant: L di/dt = v - e - R i (eq. 5), with v = v_source (kSource) or
// v = -sign(i) clamp_V while current flows in kOpen (fast decay into the
// supply), the current stopping at zero. Exact (piecewise exponential), any
// L >= 0. Returns the mean current over the stretch.
double advance_motor_current(double& i_A, double h_s, Connection c, double v_source_V, double e_V,
                             double R_ohm, double L_H, double clamp_V);

// The mean torque of one motor held at w_enc under the switching model, in
// periodic steady state (after `periods` PWM periods from zero current).
double switching_mean_torque_Nm(const RobotParams& p, const DriveModel& d, double duty,
                                double pwm_hz, double w_enc_rad_s, int periods = 400);

class Plant {
 public:
  // Throws boram::Error for parameters the simulation cannot use.
  Plant(const RobotParams& robot, const SimulationParams& sim, const Apparatus& apparatus,
        std::uint64_t seed = 1);

  // Holds `input` for `dt_s` and advances the state (fixed steps of at most
  // sim.step_s; with switching, also cut at every PWM edge). A fallen robot
  // (|theta| >= pi/2, lying on the floor) stays where it is.
  void step(double dt_s, const DriveInput& input);
  // Samples the sensors now (noise drawn from the plant's generator).
  SensorReading sense();

  const PlantState& state() const { return state_; }
  // Replaces the state (initial conditions). Keeps the wheel angles of a
  // balancing robot consistent with x and theta.
  void set_state(const PlantState& s);
  // The encoders count from zero at the present wheel angles (as the
  // firmware's counters do when it starts). Construction does this too.
  void reset_encoders();
  // Prescribed motion (a body moved by hand, as in an imu run): sets the state
  // and the accelerations the accelerometer sees, keeping the encoder zero.
  void impose_motion(const PlantState& s, double x_ddot_m_s2, double theta_ddot_rad_s2);
  // Lets the drop weight, or the swing test's body, go (each is held still
  // until then).
  void release_weight();
  // Balance: moves the body's centre of gravity `rad` ahead of the body axis
  // (the paper's section 10 "change in CG").
  void set_cg_offset(double rad) { cg_offset_rad_ = rad; }
  // Balance: an extra body rate added to d(theta)/dt (the paper's section 10
  // pulse on the theta-dot state).
  void set_body_rate_disturbance(double rad_s) { body_rate_disturbance_ = rad_s; }
  // Balance: the floor rises by `rad` ahead (+x); theta stays the tilt from
  // the true vertical.
  void set_slope(double rad) { slope_rad_ = rad; }
  bool fallen() const { return fallen_; }
  // Kinetic plus potential energy of the moving parts (body, wheels and
  // actuators, the weight while it hangs on the string; with backlash the
  // drives' own and the gear contact's spring).
  double mechanical_energy_J() const;
  // Last accelerations, for the accelerometer.
  double x_ddot_m_s2() const { return x_ddot_; }
  double theta_ddot_rad_s2() const { return theta_ddot_; }

  const RobotParams& robot() const { return robot_; }
  const SimulationParams& sim() const { return sim_; }
  const Apparatus& apparatus() const { return apparatus_; }

 private:
  using Vec = std::array<double, 12>;
  Vec pack() const;
  void unpack(const Vec& s);
  // Derivative of the packed state; `motor_torque` per wheel is either fixed
  // (switching) or computed from the state (average model). With backlash,
  // `contact` is the gear contact's mode (contact_mode) to apply, or
  // kContactOfState for the state's own.
  static constexpr int kContactOfState = 2;
  Vec derivative(const Vec& s, const std::array<double, 2>* fixed_motor_torque,
                 int contact = kContactOfState) const;
  double motor_torque_average(int wheel, double w_enc) const;
  // Both motors' torques of the average model: motor_torque_average's unless
  // the battery's resistance couples the two or the driver's drop rises
  // with the current (supply_losses_).
  std::array<double, 2> motor_torques_average(const std::array<double, 2>& w_enc) const;
  // The rate each motor turns at relative to the body: its drive's with
  // backlash, else its wheel's (the same number).
  double motor_rate(std::size_t wheel) const {
    return backlash_ ? state_.drive_rate_rad_s[wheel] : state_.wheel_rate_rad_s[wheel];
  }
  // Without backlash the drive is the wheel: copies the wheel's angle and rate.
  void sync_drive();
  // Backlash: > 0 while the teeth on `side` (+1: the wheel ahead of the
  // drive, -1: behind) push; which side pushes (0: none), for a packed state.
  double contact_margin(const Vec& s, int side) const;
  int contact_mode(const Vec& s) const;
  // Backlash: the torque (both sides) the wheels receive from the drives
  // through the gear contact in mode `contact`, for delta = wheel angle -
  // drive angle.
  double contact_torque(int contact, double delta_rad, double delta_rate_rad_s) const;
  // One classical RK4 step of the packed state, the contact held in `contact`.
  Vec rk4_state(const Vec& s0, double h, const std::array<double, 2>* fixed, int contact) const;
  // Backlash: RK4 over h, the step cut where the teeth meet or part.
  Vec rk4_contacts(const Vec& s0, double h, const std::array<double, 2>* fixed, int depth) const;
  void rk4(double h, const std::array<double, 2>* fixed_motor_torque, bool locate_detach = true);
  void update_derived();
  double emf_divider_V() const;  // the divider's open-circuit (Thevenin) voltage now
  double weight_drop(const Vec& s) const;

  RobotParams robot_;
  SimulationParams sim_;
  Apparatus apparatus_;
  // Each wheel's motor (robot_ with that wheel's K and R) and drive (sim_.drive
  // with its drops): SimulationParams::wheel applied.
  std::array<RobotParams, 2> wheel_robot_;
  std::array<DriveModel, 2> wheel_drive_;
  PlantState state_;
  DriveInput input_;
  double pwm_phase_s_ = 0;
  double cg_offset_rad_ = 0, body_rate_disturbance_ = 0, slope_rad_ = 0;
  BalanceMassTerms mass_terms_;  // balance: the mechanics' constants
  // Backlash (balance, sim.backlash_rad > 0): the wheels' and body's terms
  // without the drives' inertia, which is its own degree of freedom; per
  // side J_d, the contact's stiffness k and damping c, and half the gap.
  bool backlash_ = false;
  BalanceMassTerms wheel_terms_;
  double drive_inertia_kgm2_ = 0, contact_stiffness_Nm_per_rad_ = 0;
  double contact_damping_Nm_s_per_rad_ = 0, half_gap_rad_ = 0;
  double max_step_s_ = 0;  // sim.step_s, or shorter to resolve the contact
  // battery_resistance_ohm or driver_drop_ohm set (else the plant's motor
  // models are exactly the ones without them).
  bool supply_losses_ = false;
  // gear_efficiency below 1 (bench): the rotor side's inertia J - J_w and the
  // wheel's J_w (inertia_split with the drive on the body, as the swing's).
  bool gear_losses_ = false;
  double rotor_inertia_kgm2_ = 0, wheel_side_inertia_kgm2_ = 0;
  double release_angle_rad_ = 0;
  std::array<double, 2> encoder_zero_rad_{};
  double gyro_bias_ = 0;
  double x_ddot_ = 0, theta_ddot_ = 0;
  std::array<double, 2> last_torque_{};
  double emf_filtered_V_ = 0;  // the voltage on the divider's capacitor (A5)
  // The accelerometers' filtered outputs (x, y, in g units times g), and
  // their input: the specific force at the IMU for these accelerations.
  std::array<double, 2> accel_filtered_{};
  std::array<double, 2> imu_specific_force(double x_ddot, double theta_ddot) const;
  bool fallen_ = false;
  std::mt19937_64 rng_;
};

}  // namespace boram
