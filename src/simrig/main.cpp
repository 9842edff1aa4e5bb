// boram-simrig: a firmware ELF in simavr against the simulated robot, its
// serial port on a pseudo-terminal (docs/firmware.md); with
// `--apparatus balance --trace`, the balancing firmware through a scenario
// (simrig/balance_run.hpp) with no pty.
#include <fcntl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <poll.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <thread>

#include "core/drop_weight.hpp"
#include "core/envelope.hpp"
#include "core/error.hpp"
#include "core/synth.hpp"
#include "formats/atomic_file.hpp"
#include "formats/boards.hpp"
#include "formats/experiment.hpp"
#include "formats/intel_hex.hpp"
#include "formats/params.hpp"
#include "formats/scenario.hpp"
#include "formats/simulation_params.hpp"
#include "formats/trace_csv.hpp"
#include "simrig/balance_run.hpp"
#include "simrig/elf_device.hpp"
#include "simrig/rig.hpp"

namespace {

std::atomic<bool> g_stop{false};
std::atomic<bool> g_reset{false};
extern "C" void on_signal(int) { g_stop = true; }
extern "C" void on_reset_signal(int) { g_reset = true; }

struct Options {
  std::string firmware;
  std::string mcu;     // empty: the ELF's own (simrig/elf_device.hpp)
  std::string wiring;  // empty: the ELF's own (src/onboard/boram_wiring.h)
  std::vector<std::string> plant;
  std::string pty;
  std::string apparatus = "free";
  double load_mass_kg = boram::kPaperRigLoadMass_kg,
         pulley_radius_m = boram::kPaperRigPulleyRadius_m;
  double drop_m = 0.5, release_after_s = 1.0;
  double emf_divider_gain = 0;  // > 0: the drop-weight wheel's motor on the A5 divider
  std::string wheel = "right";  // the paper's Table 2: the right motor
  std::string experiment;       // drop-weight, swing: the set-up from this file
  // Swing (docs/swing.md): held this far from hanging straight down, let go
  // release_after_s after logging starts; a point mass added on the body's
  // axis (0 and 0: the plain body).
  double deflection_rad = 0.8, added_mass_kg = 0, added_mass_distance_m = 0;
  std::string motor_leads = "connected";
  std::string imu = "connected";  // an MPU-6050 build's sensor on the TWI, or unplugged
  double imu_fails_after_s = -1;  // >= 0: the sensor holds the bus low from then on
  bool fast = false;
  double duration_s = 0;
  std::uint64_t seed = 1;
  std::string trace;      // balance: run the scenario, write the plant's trace here
  std::string scenario;   // balance: a scenario file (default: the paper's section 10)
  bool envelope = false;  // balance: the envelope of the compiled firmware
  double envelope_resolution = 0.02;
  // Emulates a board that resets when the host opens its port (DTR through
  // the auto-reset capacitor): the boot loader runs this long, swallowing
  // what the host sends, before the sketch starts again. 0: no reset.
  double reset_on_open_s = 0;
  // diecimila | uno | nano | nano-old | FILE.hex: the board's boot loader at
  // the top of flash; every reset (and the host's opening the pty) starts it.
  std::string bootloader;
};

// The boot loader file a board of formats/boards.hpp carries: the Arduino
// core's (hardware/arduino/avr/bootloaders/), but optiboot built from the
// core's source (cmake/simrig.cmake: the core's own HEX overflows the boot
// section).
std::string boot_loader_file(const boram::ArduinoBoard& b) {
  return b.optiboot ? std::string(BORAM_OPTIBOOT_328_HEX)
                    : std::string(BORAM_ARDUINO_BOOTLOADERS_DIR) + "/" + b.boot_loader_hex;
}

// --bootloader: a board's, or a HEX file's on the MCU of --mcu or the ELF
// (its boot section the smallest of the MCU's four sizes that holds it).
boram::simrig::BootLoader resolve_boot_loader(Options& o) {
  if (const boram::ArduinoBoard* b = boram::find_arduino_board(o.bootloader)) {
    if (!o.mcu.empty() && o.mcu != b->mcu) {
      throw boram::Error(
          fmt::format("--bootloader {} is the {}'s, not the {} of --mcu", b->name, b->mcu, o.mcu));
    }
    if (!o.firmware.empty()) {
      const std::string elf_mcu = boram::simrig::choose_mcu(o.firmware, o.mcu);
      if (elf_mcu != b->mcu) {
        throw boram::Error(fmt::format("{}: built for the {}; --bootloader {} is the {}'s",
                                       o.firmware, elf_mcu, b->name, b->mcu));
      }
    }
    o.mcu = b->mcu;
    return {boot_loader_file(*b), b->boot_start_bytes};
  }
  if (o.mcu.empty() && !o.firmware.empty()) o.mcu = boram::simrig::choose_mcu(o.firmware, "");
  const boram::AvrMcu* mcu = boram::find_avr_mcu(o.mcu);
  if (mcu == nullptr) {
    throw boram::Error(fmt::format("--bootloader {}: give --mcu ({}), or a board: {}", o.bootloader,
                                   fmt::join(boram::simrig::supported_mcus(), " or "),
                                   boram::arduino_board_list()));
  }
  const boram::HexImage image = boram::read_intel_hex(o.bootloader);
  const std::uint32_t flash = mcu->flash_bytes;
  const std::uint32_t smallest = mcu->smallest_boot_bytes;
  for (std::uint32_t size = smallest; size <= 8 * smallest; size *= 2) {
    if (flash - size <= image.begin_bytes()) return {o.bootloader, flash - size};
  }
  throw boram::Error(fmt::format(
      "{}: starts at 0x{:04X}, below the {}'s largest boot section (0x{:04X}): not a boot loader",
      o.bootloader, image.begin_bytes(), o.mcu, flash - 8 * smallest));
}

// A pseudo-terminal in raw mode, its slave linked at `link`.
class Pty {
 public:
  explicit Pty(const std::string& link) : link_(link) {
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY);
    if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0) {
      throw boram::Error(fmt::format("cannot create a pseudo-terminal: {}", std::strerror(errno)));
    }
    const char* slave_name = ::ptsname(master_);
    // Keep a slave descriptor open: the master then never reads EIO when the
    // client closes, and the line discipline is raw before anyone opens it.
    slave_ = ::open(slave_name, O_RDWR | O_NOCTTY);
    termios t{};
    ::tcgetattr(slave_, &t);
    ::cfmakeraw(&t);
    ::tcsetattr(slave_, TCSANOW, &t);
    ::fcntl(master_, F_SETFL, ::fcntl(master_, F_GETFL) | O_NONBLOCK);
    // Packet mode: each read of the master starts with a status byte, which
    // tells when the host flushed the line (as every boram command does
    // right after it opens a port): the rig's stand-in for DTR rising.
    int on = 1;
    ::ioctl(master_, TIOCPKT, &on);
    struct stat st {};
    if (::lstat(link.c_str(), &st) == 0) {
      if (!S_ISLNK(st.st_mode)) {
        throw boram::Error(
            fmt::format("{}: exists and is not a symbolic link; not replacing it", link));
      }
      ::unlink(link.c_str());
    }
    if (::symlink(slave_name, link.c_str()) != 0) {
      throw boram::Error(fmt::format("{}: cannot create the link: {}", link, std::strerror(errno)));
    }
  }
  ~Pty() {
    ::unlink(link_.c_str());
    if (slave_ >= 0) ::close(slave_);
    if (master_ >= 0) ::close(master_);
  }
  int master() const { return master_; }

 private:
  std::string link_;
  int master_ = -1, slave_ = -1;
};

// --apparatus balance --trace: the scenario with no pty; 0 when the robot
// stayed up, 1 when it fell.
int run_scenario(const Options& o, boram::simrig::Rig& rig) {
  boram::Scenario scenario;
  if (!o.scenario.empty()) {
    boram::ScenarioFile file = boram::read_scenario(o.scenario);
    for (const auto& w : file.warnings) fmt::print(stderr, "warning: {}\n", w);
    scenario = file.scenario;
  }
  if (o.duration_s > 0) scenario.duration_s = o.duration_s;
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const boram::simrig::BalanceRun run = boram::simrig::run_balance(rig, scenario);
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  boram::write_file_atomically(o.trace, boram::closed_loop_trace_csv(run.trace, false));
  const std::uint16_t worst = run.step_cycles_max;
  // The firmware's control period, from the steps it ran (D13's rises).
  const double period_cycles =
      run.steps > 0 ? run.duration_s * boram::simrig::kFcpuHz / static_cast<double>(run.steps) : 0;
  if (run.stayed_up) {
    fmt::print("stayed up for {:.3f} s: max |theta| {:.4f} rad\n", run.duration_s,
               run.max_abs_theta_rad);
  } else {
    fmt::print("fell at {:.3f} s{}\n", run.fall_time_s,
               run.ever_driven
                   ? (run.driven_after_fall ? ", motors still driven 0.2 s later" : ", motors cut")
                   : ", motors never driven");
  }
  if (!run.telemetry.empty()) {
    const bb_telemetry& last = run.telemetry.back();
    static const char* const kModes[] = {"waiting", "balancing", "fallen", "fault"};
    fmt::print(
        "firmware: mode {}, faults 0x{:02x}, gains from {}; control step worst {} cycles "
        "({:.3f} ms, {:.1f} % of the {:.0f}-cycle period) over {} steps\n",
        last.mode < 4 ? kModes[last.mode] : "unknown", last.faults,
        last.gains_source ? "EEPROM" : "the header", worst, worst / 16000.0,
        period_cycles > 0 ? 100.0 * worst / period_cycles : 0.0, period_cycles, run.steps);
  } else {
    fmt::print("firmware: no telemetry received (not the balancing firmware?)\n");
  }
  fmt::print(stderr, "boram-simrig: {:.3f} s of firmware time in {:.3f} s; trace in {}\n",
             run.duration_s, wall, o.trace);
  return run.stayed_up ? 0 : 1;
}

// --apparatus balance --envelope: core/envelope.hpp's search, each run the
// compiled firmware from its reset on a fresh rig through
// envelope_scenario(kind, size). Exit 0 when it stands still undisturbed.
int run_envelope(const Options& o, const boram::RobotParams& robot,
                 const boram::SimulationParams& sim, const boram::simrig::RigOptions& ro) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const boram::Envelope e = boram::search_envelope(
      [&](boram::EnvelopeKind kind, double size) {
        boram::simrig::Rig rig(o.firmware, robot, sim, ro);
        return boram::simrig::run_balance(rig, boram::envelope_scenario(kind, size)).stayed_up;
      },
      o.envelope_resolution);
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!e.stands_still) {
    fmt::print("envelope: the robot does not stand still undisturbed (no envelope)\n");
    return 1;
  }
  auto row = [](const char* what, const boram::EnvelopeBound& b, const char* unit) {
    fmt::print("  {:<28} {:.4g} {} {}\n", what, b.largest_survived, unit,
               b.capped ? std::string("(the search's cap: stayed up)")
                        : fmt::format("(falls at {:.4g})", b.smallest_fallen));
  };
  fmt::print(
      "envelope of the compiled firmware (each disturbance alone, {:g} s after standing "
      "still, {:g} s runs, to {:g} %):\n",
      boram::kEnvelopeStart_s, boram::kEnvelopeDuration_s, 100 * o.envelope_resolution);
  row(fmt::format("tilt knock (in {:g} s)", boram::kKnockDuration_s).c_str(), e.tilt_rad, "rad");
  row("centre-of-gravity shift", e.cg_shift_rad, "rad");
  row(fmt::format("push ({:g} s body-rate pulse)", boram::kEnvelopePushWidth_s).c_str(),
      e.push_rad_s, "rad/s");
  // Why this bound and the section 10 scenario's run can disagree
  // (docs/balancing.md, "Measured"): not the same moment of the firmware's run.
  fmt::print(
      "note: each disturbance comes {:g} s into the firmware's control loop, {:g} s after it "
      "arms (it balances once held upright {:g} s); the section 10 scenario's "
      "centre-of-gravity shift comes at {:g} s. The compiled firmware holds less in its first "
      "seconds of balancing, while its Kalman filter settles: on the paper's robot it falls "
      "with a 0.1 rad shift at 1 s and stays up with it at 2 s and at 5 s. A scenario file "
      "(--scenario, theta_step_time_s) runs a disturbance at another time.\n",
      boram::kEnvelopeStart_s, boram::kEnvelopeStart_s - static_cast<double>(BB_ARM_TIME_S),
      static_cast<double>(BB_ARM_TIME_S), boram::Scenario{}.theta_step_time_s);
  fmt::print(stderr, "boram-simrig: {} runs in simavr in {:.1f} s\n", e.runs, wall);
  return 0;
}

int run(Options& o) {
  boram::ParamSet params = boram::ParamSet::load(o.plant);
  for (const auto& w : params.warnings()) fmt::print(stderr, "warning: {}\n", w);
  boram::RobotParams robot = boram::robot_params(params);
  boram::SimulationParams sim = boram::simulation_params(params);
  boram::simrig::RigOptions ro;
  ro.seed = o.seed;
  if (!o.bootloader.empty()) ro.boot_loader = resolve_boot_loader(o);
  ro.mcu = o.mcu;
  ro.wiring = o.wiring;
  ro.motor_sign = sim.motor_polarity;
  ro.leads_unplugged = o.motor_leads == "unplugged";
  ro.imu_unplugged = o.imu == "unplugged";
  ro.imu_fails_after_s = o.imu_fails_after_s;
  if (o.apparatus == "free") {
    ro.apparatus.kind = boram::ApparatusKind::kClamped;
  } else if (o.apparatus == "drop-weight") {
    ro.apparatus.kind = boram::ApparatusKind::kDropWeight;
    ro.apparatus.load_mass_kg = o.load_mass_kg;
    ro.apparatus.pulley_radius_m = o.pulley_radius_m;
    ro.apparatus.drop_m = o.drop_m;
    ro.apparatus.wheel = o.wheel == "right" ? 1 : 0;
    ro.release_after_s = o.release_after_s;
    if (o.emf_divider_gain > 0) {
      // docs/drop-weight.md, "Measuring K from the back-emf": that wheel's
      // motor leads off the L293D and across the divider into A5.
      sim.sensors.emf_divider_gain = o.emf_divider_gain;
      sim.sensors.emf_wheel = ro.apparatus.wheel;
      ro.emf_wheel = ro.apparatus.wheel;
    }
  } else if (o.apparatus == "swing") {
    ro.apparatus.kind = boram::ApparatusKind::kSwing;
    ro.release_after_s = o.release_after_s;
    ro.swing_deflection_rad = o.deflection_rad;
    // The IMU stays where it is on the body when the mass is added.
    if (sim.sensors.imu_height_m < 0) sim.sensors.imu_height_m = robot.body_cg_distance_m;
    robot = boram::with_added_mass(robot, o.added_mass_kg, o.added_mass_distance_m);
  } else {
    ro.apparatus.kind = boram::ApparatusKind::kBalance;
  }
  if (o.envelope) return run_envelope(o, robot, sim, ro);
  boram::simrig::Rig rig(o.firmware, robot, sim, ro);
  if (!o.trace.empty()) return run_scenario(o, rig);

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  // SIGUSR1: the firmware resets (its RESET pin pulled), as a brown-out or a
  // loose wire would do mid-run; the plant and the pty stay.
  struct sigaction sr {};
  sr.sa_handler = on_reset_signal;
  sigemptyset(&sr.sa_mask);
  sigaction(SIGUSR1, &sr, nullptr);
  signal(SIGPIPE, SIG_IGN);

  Pty pty(o.pty);
  fmt::print("ready {}\n", o.pty);
  std::fflush(stdout);

  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  std::uint64_t dropped = 0;
  std::vector<std::uint8_t> out;
  std::uint8_t in[256];
  long steps = 0;
  // With --fast the firmware's time runs ahead of the host's: capture pings
  // every 20 ms of its own (wall) time, but a loaded machine may not run it
  // for a few hundred ms, which at 5x real time is more than the firmware's
  // 1 s watchdog. So, while the host has been heard within the last second
  // of wall time, the firmware may not run more than kHostLeadS of its time
  // past the host's last byte; a host silent for a whole second is really
  // silent, and the firmware runs on (its watchdog trips as on a board).
  constexpr double kHostLeadS = 0.25;
  double host_heard_fw_s = -1;  // firmware time of the host's last byte
  auto host_heard = Clock::now();
  // --reset-on-open: the firmware time until which the boot loader runs
  // (-1: the sketch is running).
  double boot_until_s = -1;
  std::uint64_t opens = 0;
  auto read_host = [&]() {
    bool any = false;
    for (;;) {
      const ssize_t n = ::read(pty.master(), in, sizeof in);
      if (n <= 0) break;
      if (in[0] != TIOCPKT_DATA) {  // a status packet: the host flushed the line
        if ((in[0] & TIOCPKT_FLUSHREAD) != 0 && !o.bootloader.empty()) {
          // DTR's pulse through the auto-reset capacitor: the real boot
          // loader runs and takes what the host sends.
          rig.reset_firmware();
          ++opens;
        } else if ((in[0] & TIOCPKT_FLUSHREAD) != 0 && o.reset_on_open_s > 0) {
          rig.reset_firmware();  // the sketch stops at once: motors off
          boot_until_s = rig.time_s() + o.reset_on_open_s;
          ++opens;
        }
        continue;
      }
      any = true;
      if (boot_until_s >= 0) continue;  // the boot loader swallows it
      rig.board().uart_send(in + 1, static_cast<std::size_t>(n - 1));
    }
    if (any) {
      host_heard_fw_s = rig.time_s();
      host_heard = Clock::now();
    }
  };
  while (!g_stop) {
    if (g_reset.exchange(false)) {
      rig.reset_firmware();
      fmt::print(stderr, "boram-simrig: firmware reset (SIGUSR1) at {:.6f} s of firmware time\n",
                 rig.time_s());
    }
    rig.step();
    if (++steps % 50 != 0) continue;  // every millisecond of firmware time
    if (boot_until_s >= 0) {
      // In the boot loader the sketch does not run: what it would send is
      // not sent, and it starts from its reset when the loader is done.
      rig.board().uart_out().clear();
      if (rig.time_s() >= boot_until_s) {
        rig.reset_firmware();
        boot_until_s = -1;
      }
    }
    // Host -> firmware.
    read_host();
    while (o.fast && !g_stop && host_heard_fw_s >= 0 &&
           rig.time_s() - host_heard_fw_s > kHostLeadS &&
           Clock::now() - host_heard < std::chrono::seconds(1)) {
      pollfd p{pty.master(), POLLIN, 0};
      ::poll(&p, 1, 5);
      read_host();
    }
    // Firmware -> host. Paced to real time, a host that does not read in
    // time loses bytes, as from a real board. With --fast the firmware's
    // time is the simulation's own, so the rig waits for room in the pty
    // instead: a loaded machine that delays the host must not lose frames
    // that a real line would have carried.
    auto& q = rig.board().uart_out();
    if (!q.empty()) {
      out.assign(q.begin(), q.end());
      q.clear();
      std::size_t done = 0;
      for (;;) {
        const ssize_t n = ::write(pty.master(), out.data() + done, out.size() - done);
        if (n > 0) done += static_cast<std::size_t>(n);
        if (done == out.size() || !o.fast || g_stop) break;
        pollfd p{pty.master(), POLLOUT, 0};
        ::poll(&p, 1, 100);
      }
      dropped += out.size() - done;
    }
    if (o.duration_s > 0 && rig.time_s() >= o.duration_s) break;
    if (!o.fast) {
      const double ahead = rig.time_s() - std::chrono::duration<double>(Clock::now() - t0).count();
      if (ahead > 0.002) std::this_thread::sleep_for(std::chrono::duration<double>(ahead));
    }
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  fmt::print(stderr,
             "boram-simrig: {:.3f} s of firmware time in {:.3f} s ({:.2f}x real time), "
             "{} encoder edges, {} bytes dropped (host not reading), {} firmware resets ({} on "
             "the host's opening the port)\n",
             rig.time_s(), wall, wall > 0 ? rig.time_s() / wall : 0.0, rig.edges(), dropped,
             rig.board().resets(), opens);
  return 0;
}

// The drop-weight or swing set-up from the experiment file (--experiment),
// under any flag given explicitly: the rig and `boram capture` read one file.
void apply_experiment(const CLI::App& app, Options& o) {
  const boram::Experiment e = boram::read_experiment(o.experiment);
  for (const std::string& w : e.warnings) fmt::print(stderr, "warning: {}\n", w);
  if (e.spec.experiment != o.apparatus) {
    throw boram::Error(
        fmt::format("{}: experiment = '{}', not {}", o.experiment, e.spec.experiment, o.apparatus));
  }
  auto unless_given = [&app](const char* flag, auto& field, auto value) {
    if (app.get_option(flag)->count() == 0) field = value;
  };
  if (o.apparatus == "swing") {
    unless_given("--deflection-rad", o.deflection_rad, e.spec.deflection_rad);
    unless_given("--release-after-s", o.release_after_s, e.spec.hold_s);
    unless_given("--added-mass-kg", o.added_mass_kg, e.spec.added_mass_kg);
    unless_given("--added-mass-distance-m", o.added_mass_distance_m, e.spec.added_mass_distance_m);
    return;
  }
  unless_given("--load-mass-kg", o.load_mass_kg, e.spec.load_mass_kg);
  unless_given("--pulley-radius-m", o.pulley_radius_m, e.spec.pulley_radius_m);
  unless_given("--drop-m", o.drop_m, e.spec.drop_m);
  unless_given("--release-after-s", o.release_after_s, e.spec.release_s);
  unless_given("--wheel", o.wheel, std::string(e.spec.drop_wheel == 1 ? "right" : "left"));
  unless_given("--emf-divider-gain", o.emf_divider_gain, e.spec.emf_divider_gain);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "boram-simrig: a firmware in simavr (the ATmega168 or ATmega328P it is built for,\n"
      "16 MHz) against the simulated robot, its serial port on a pseudo-terminal.\n"
      "Signals: SIGINT/SIGTERM stop it (the link is removed); SIGUSR1 resets the\n"
      "firmware (simavr's avr_reset, as the RESET pin would) and the run goes on"};
  app.set_version_flag("--version", "boram-simrig " BORAM_VERSION);
  Options o;
  auto* firmware = app.add_option("--firmware", o.firmware,
                                  "firmware ELF (optional with --bootloader: erased flash, as a "
                                  "fresh board's, for boram flash to write)")
                       ->check(CLI::ExistingFile);
  auto* bootloader =
      app.add_option(
             "--bootloader", o.bootloader,
             boram::arduino_board_list(" | ") +
                 " | FILE.hex: run that board's boot loader from "
                 "the Arduino core (ATmegaBOOT_168_diecimila; optiboot for the 328P, built from "
                 "the core's source; ATmegaBOOT_168_atmega328) at the top of flash: every reset "
                 "starts it, opening the pty resets the board (DTR), and what it writes to flash "
                 "stays until the rig ends; a FILE.hex needs --mcu or --firmware for its MCU")
          ->check(CLI::Validator(
              [](const std::string& v) -> std::string {
                if (boram::find_arduino_board(v) != nullptr) return {};
                if (::access(v.c_str(), R_OK) != 0) {
                  return "not a board (" + boram::arduino_board_list() + ") nor a readable file";
                }
                return {};
              },
              "BOARD|FILE"));
  app.add_option("--plant", o.plant, "parameter file(s) of the simulated robot (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  auto* pty = app.add_option("--pty", o.pty, "path of the link to the pseudo-terminal");
  app.add_option(
      "--experiment", o.experiment,
      "drop-weight: take the weight's mass, the rim, the fall, the release time, the wheel and "
      "the back-emf divider from this experiment file (the one boram capture runs); swing: the "
      "deflection, the hold (hold_s, the release time) and the added mass; a flag given as well "
      "overrides it");
  app.add_option("--apparatus", o.apparatus,
                 "free (clamped body, wheels free) | drop-weight | balance (standing on the "
                 "floor) | swing (held by the axle, wheels clamped, the body hanging as a "
                 "pendulum, let go from --deflection-rad after --release-after-s) "
                 "(default free)")
      ->check(CLI::IsMember({"free", "drop-weight", "balance", "swing"}));
  app.add_option("--load-mass-kg", o.load_mass_kg,
                 fmt::format("drop weight's mass [kg] (default {})", boram::kPaperRigLoadMass_kg))
      ->check(CLI::PositiveNumber);
  app.add_option(
         "--pulley-radius-m", o.pulley_radius_m,
         fmt::format("rim the string is wound on [m] (default {})", boram::kPaperRigPulleyRadius_m))
      ->check(CLI::PositiveNumber);
  app.add_option("--drop-m", o.drop_m, "fall before the string leaves the rim [m] (default 0.5)")
      ->check(CLI::PositiveNumber);
  app.add_option("--release-after-s", o.release_after_s,
                 "drop-weight, swing: let the weight (the body) go this long after logging "
                 "starts [s] (default 1)")
      ->check(CLI::NonNegativeNumber);
  auto* deflection =
      app.add_option("--deflection-rad", o.deflection_rad,
                     "swing: the body held this far from hanging straight down until let go "
                     "[rad], in (0, 2.5) (default 0.8)")
          ->check(CLI::Validator(
              [](const std::string& v) -> std::string {
                double x = 0;
                if (!CLI::detail::lexical_cast(v, x) || !(x > 0 && x < 2.5)) {
                  return "must be above 0 and below 2.5 rad";
                }
                return {};
              },
              "(0, 2.5)"));
  auto* added_mass =
      app.add_option("--added-mass-kg", o.added_mass_kg,
                     "swing: a point mass added on the body's axis [kg] (default 0: the "
                     "plain body; needs --added-mass-distance-m)")
          ->check(CLI::NonNegativeNumber);
  auto* added_distance =
      app.add_option("--added-mass-distance-m", o.added_mass_distance_m,
                     "swing: the added mass's distance from the axle along the body's axis [m] "
                     "(default 0)")
          ->check(CLI::NonNegativeNumber);
  app.add_option("--wheel", o.wheel,
                 "wheel the string is wound on: left | right (default right, the paper's Table 2)")
      ->check(CLI::IsMember({"left", "right"}));
  app.add_option("--motor-leads", o.motor_leads,
                 "connected | unplugged: the motors' leads at the L293D (default connected; "
                 "unplugged: no motor current at all, as docs/drop-weight.md asks for fast drops)")
      ->check(CLI::IsMember({"connected", "unplugged"}));
  app.add_option("--imu", o.imu,
                 "connected | unplugged: an MPU-6050 firmware's sensor on the TWI (A4/A5), "
                 "attached for an ELF built with it (default connected; unplugged: nothing "
                 "answers at 0x68, the firmware's fault)")
      ->check(CLI::IsMember({"connected", "unplugged"}));
  app.add_option("--imu-fails-after-s", o.imu_fails_after_s,
                 "an MPU-6050 firmware's sensor holds the bus (SDA) low from this many seconds "
                 "of simulated time on: no START completes, its readings stop (default: never)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--emf-divider-gain", o.emf_divider_gain,
                 "drop-weight: the weight's wheel's motor leads on the back-emf divider into A5, "
                 "of this gain R2/(R1+R2) (docs/drop-weight.md; default: no divider)")
      ->check(CLI::Range(0.0, 0.999));
  auto* reset_on_open =
      app.add_option("--reset-on-open", o.reset_on_open_s,
                     "emulate a board that resets when its port is opened (an Uno, a Nano or a "
                     "Diecimila with auto-reset): each time the host opens the pty the firmware "
                     "resets and the boot loader runs this long [s], swallowing what the host "
                     "sends, before the sketch starts (default 0: no reset)")
          ->check(CLI::Range(0.0, 10.0));
  app.add_option("--mcu", o.mcu,
                 "the MCU to run the firmware on: atmega168 | atmega328p (default: the one the "
                 "ELF is built for; a firmware built for another is refused)")
      ->check(CLI::IsMember(boram::simrig::supported_mcus()));
  app.add_option("--wiring", o.wiring,
                 "the board's wiring: l293d (the paper's) | tb6612 (an Uno with a TB6612FNG) "
                 "(default: the one the ELF is built for; a firmware built for another is "
                 "refused)")
      ->check(CLI::IsMember(boram::simrig::supported_wirings()));
  app.add_option("--seed", o.seed, "seed of the plant's sensor noise (default 1)");
  app.add_flag("--fast", o.fast,
               "run as fast as possible instead of paced to real time (and wait for the host "
               "to read rather than drop bytes)");
  app.add_option("--duration", o.duration_s,
                 "stop after this much firmware time [s] (default: until SIGINT/SIGTERM; "
                 "with --trace: the scenario's duration)")
      ->check(CLI::PositiveNumber);
  auto* trace = app.add_option(
      "--trace", o.trace,
      "balance: run the scenario without a pty and write the plant's trace (CSV) here; "
      "exit 0 if the robot stayed up, 1 if it fell");
  app.add_option("--scenario", o.scenario,
                 "balance with --trace: scenario file (default: the paper's section 10)")
      ->check(CLI::ExistingFile)
      ->needs(trace);
  auto* envelope = app.add_flag(
      "--envelope", o.envelope,
      "balance: find the largest tilt knock, centre-of-gravity shift and push the compiled "
      "firmware survives, each alone, 1 s after standing still (as boram simulate --envelope; "
      "use the firmware built without --scenario, which makes no reference step)");
  app.add_option("--envelope-resolution", o.envelope_resolution,
                 "--envelope: stop when the smallest size that fell is within this fraction of "
                 "the largest that stayed up (default 0.02)")
      ->check(CLI::Range(0.001, 1.0))
      ->needs(envelope);
  pty->excludes(trace);
  reset_on_open->excludes(bootloader);  // the real boot loader takes its own time
  envelope->excludes(pty)->excludes(trace);
  try {
    app.parse(argc, argv);
    if (firmware->count() == 0 && bootloader->count() == 0) {
      throw CLI::RequiredError("--firmware (or --bootloader)");
    }
    if (o.trace.empty() && o.pty.empty() && !o.envelope) {
      throw CLI::RequiredError("--pty (or --trace, or --envelope)");
    }
    if (o.envelope && o.apparatus != "balance") {
      throw CLI::ValidationError("--envelope", "needs --apparatus balance");
    }
    if (o.emf_divider_gain > 0 && o.apparatus != "drop-weight") {
      throw CLI::ValidationError("--emf-divider-gain", "needs --apparatus drop-weight");
    }
    if (!o.trace.empty() && o.apparatus != "balance") {
      throw CLI::ValidationError("--trace", "needs --apparatus balance");
    }
    if (!o.experiment.empty() && o.apparatus != "drop-weight" && o.apparatus != "swing") {
      throw CLI::ValidationError("--experiment", "needs --apparatus drop-weight or swing");
    }
    for (const CLI::Option* swing_only : {deflection, added_mass, added_distance}) {
      if (swing_only->count() > 0 && o.apparatus != "swing") {
        throw CLI::ValidationError(swing_only->get_name(), "needs --apparatus swing");
      }
    }
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Usage errors exit 2 with one `error:` line, as boram's (docs/usage.md
    // and docs/reliability.md).
    fmt::print(stderr, "error: {} (run with --help for usage)\n", e.what());
    return 2;
  }
  try {
    if (!o.experiment.empty()) apply_experiment(app, o);
    if ((o.added_mass_kg > 0) != (o.added_mass_distance_m > 0)) {
      // Both from the flags, the file or a flag over the file.
      throw boram::Error(fmt::format(
          "added mass {} kg at {} m from the axle: give both positive (--added-mass-kg and "
          "--added-mass-distance-m), or both 0 for the plain body",
          o.added_mass_kg, o.added_mass_distance_m));
    }
    return run(o);
  } catch (const boram::Error& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 1;
  }
}
