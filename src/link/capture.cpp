#include "link/capture.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>

#include "core/error.hpp"
#include "formats/atomic_file.hpp"
#include "formats/log.hpp"
#include "onboard/boram_kalman.h"
#include "onboard/boram_protocol.h"

namespace boram {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The log file, written with whole lines only; counters are fixed-width
// metadata values rewritten in place.
class StreamingLog {
 public:
  // Never truncates a file that holds anything: with `replace` it is moved
  // to a numbered backup (its name in backup()), else refused.
  StreamingLog(const std::string& path, bool replace) : path_(path) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd_ < 0 && errno == EEXIST) {
      if (holds_nothing(path)) {
        fd_ = ::open(path.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
      } else if (replace) {
        backup_ = move_to_numbered_backup(path);
        fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
      } else {
        throw Error(
            fmt::format("{}: exists; not replacing it (a log is kept unless replacing "
                        "it is asked for, --force)",
                        path));
      }
    }
    if (fd_ < 0) {
      throw Error(fmt::format("{}: cannot write the log: {}", path, std::strerror(errno)));
    }
  }
  const std::string& backup() const { return backup_; }
  ~StreamingLog() {
    if (fd_ >= 0) ::close(fd_);
  }
  StreamingLog(const StreamingLog&) = delete;
  StreamingLog& operator=(const StreamingLog&) = delete;

  void meta(const std::string& key, const std::string& value) {
    append(fmt::format("# {} = {}\n", key, value));
  }
  // A value that changes: padded to `width`, remembered by key.
  void patchable(const std::string& key, const std::string& value, std::size_t width = 20) {
    const std::string head = fmt::format("# {} = ", key);
    patch_[key] = {offset_ + pending_.size() + head.size(), width};
    append(head + fmt::format("{:<{}}", value, width) + "\n");
  }
  void update(const std::string& key, const std::string& value) {
    auto it = patch_.find(key);
    if (it == patch_.end()) return;
    std::string v = fmt::format("{:<{}}", value, it->second.second);
    v.resize(it->second.second, ' ');
    if (::pwrite(fd_, v.data(), v.size(), static_cast<off_t>(it->second.first)) < 0) failed();
  }
  void append(const std::string& text) { pending_ += text; }
  // Writes the buffered whole lines.
  void flush() {
    std::size_t done = 0;
    while (done < pending_.size()) {
      ssize_t n = ::pwrite(fd_, pending_.data() + done, pending_.size() - done,
                           static_cast<off_t>(offset_ + done));
      if (n < 0) {
        if (errno == EINTR) continue;
        failed();
      }
      done += static_cast<std::size_t>(n);
    }
    offset_ += pending_.size();
    pending_.clear();
  }

 private:
  [[noreturn]] void failed() {
    throw Error(fmt::format("{}: cannot write the log: {}", path_, std::strerror(errno)));
  }
  // An empty file, or one of white space only (made by mktemp): nothing to lose.
  static bool holds_nothing(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    char buf[4096];
    bool blank = true;
    for (ssize_t n; blank && (n = ::read(fd, buf, sizeof buf)) > 0;) {
      for (ssize_t i = 0; i < n; ++i) {
        blank = blank && (buf[i] == ' ' || buf[i] == '\t' || buf[i] == '\r' || buf[i] == '\n');
      }
    }
    ::close(fd);
    return blank;
  }

  std::string path_;
  std::string backup_;
  int fd_ = -1;
  std::size_t offset_ = 0;
  std::string pending_;
  std::map<std::string, std::pair<std::size_t, std::size_t>> patch_;
};

// The framed link to the firmware: messages sent with their sequence
// numbers, bytes read and decoded; remembers whether the link went away, how
// many frames arrived corrupt and when the last byte came.
class FirmwareLink {
 public:
  FirmwareLink(ByteLink& link, const std::atomic<bool>& stop) : link_(link), stop_(stop) {
    bp_reader_init(&reader_);
  }

  std::string name() const { return link_.name(); }
  bool gone() const { return gone_; }
  std::uint64_t corrupt() const { return corrupt_; }
  double silent_s() const { return seconds_since(last_byte_); }
  // Starts the silence clock afresh (the run starts now).
  void restart_silence() { last_byte_ = Clock::now(); }

  void send(std::uint8_t type, const bp_configure* c = nullptr) {
    bp_message m{};
    m.type = type;
    if (c != nullptr) m.u.configure = *c;
    send(m);
  }
  // Sends `m` (its seq set here).
  void send(bp_message m) {
    m.seq = seq_++;
    std::uint8_t wire[BP_MAX_WIRE + 1];
    wire[0] = 0;  // a delimiter first: the firmware's reader starts clean
    const std::size_t n = bp_encode(&m, wire + 1);
    if (!link_.write(wire, n + 1)) gone_ = true;
  }

  // Reads what is there (waiting up to timeout_ms) and hands each valid
  // message to `on`; counts corrupt frames.
  void poll(unsigned timeout_ms, const std::function<void(const bp_message&)>& on) {
    std::uint8_t buf[512];
    const long n = link_.read(buf, sizeof buf, timeout_ms);
    if (n < 0) {
      gone_ = true;
      return;
    }
    if (n > 0) last_byte_ = Clock::now();
    for (long i = 0; i < n; ++i) {
      bp_message m;
      const int r = bp_reader_feed(&reader_, buf[i], &m);
      if (r > 0) on(m);
      if (r < 0) ++corrupt_;
    }
  }

  // Waits for a message of `type` (or an ERROR), resending `resend_type`
  // every `resend_s` (0: never); false when none came within `timeout_s`.
  bool await(std::uint8_t type, double timeout_s, bp_message& out, double resend_s = 0,
             std::uint8_t resend_type = 0) {
    const auto t0 = Clock::now();
    auto last_send = t0;
    bool got = false;
    while (!got && seconds_since(t0) < timeout_s && !stop_ && !gone_) {
      poll(50, [&](const bp_message& m) {
        if (got) return;
        if (m.type == type || (m.type == BP_ERROR && type != BP_HELLO)) {
          out = m;
          got = true;
        }
      });
      if (!got && resend_s > 0 && seconds_since(last_send) >= resend_s) {
        send(resend_type);
        last_send = Clock::now();
      }
    }
    return got;
  }

 private:
  ByteLink& link_;
  const std::atomic<bool>& stop_;
  bp_reader reader_{};
  std::uint8_t seq_ = 0;
  bool gone_ = false;
  std::uint64_t corrupt_ = 0;
  Clock::time_point last_byte_ = Clock::now();
};

// The run's frames as they arrive: sample frames become rows of the log
// (their tick and encoder counts unwrapped), the counters of `progress`
// follow, and what the firmware says of the run's end is kept.
class RunRecorder {
 public:
  RunRecorder(StreamingLog& log, CaptureProgress& progress, bool emf_a5, double period_s)
      : log_(log), p_(progress), emf_a5_(emf_a5), period_s_(period_s) {}

  bool finished() const { return finished_; }
  bool restarted() const { return restarted_; }
  bool emf_mismatch() const { return emf_mismatch_; }
  int error_code() const { return error_code_; }

  void on_message(const bp_message& msg) {
    if (msg.type == BP_SAMPLE || msg.type == BP_SAMPLE_MPU) {
      // BP_SAMPLE_MPU: the IMU fields are an MPU-6050's int16 readings.
      on_sample(msg.u.sample, msg.type == BP_SAMPLE_MPU);
    } else if (msg.type == BP_OVERRUN) {
      p_.frames_skipped = msg.u.overrun.total_skipped;
    } else if (msg.type == BP_FINISHED) {
      // Fewer samples taken than rows received: the firmware restarted (a
      // reset mid-run) and answers the STOP of a run it no longer knows.
      if (have_first_ && msg.u.finished.ticks < static_cast<std::uint64_t>(tick_) + 1) {
        restarted_ = true;
      } else {
        finished_ = true;
        fw_ticks_ = msg.u.finished.ticks;
      }
    } else if (msg.type == BP_ERROR) {
      error_code_ = msg.u.error.code;
    }
  }

  // The counters from the frames so far, `corrupt` frames failed their
  // check, patched into the log.
  void update_counters(std::uint64_t corrupt) {
    const std::uint64_t taken =
        finished_ ? fw_ticks_ : (have_first_ ? static_cast<std::uint64_t>(tick_) + 1 : 0);
    p_.frames_lost =
        taken > p_.samples + p_.frames_skipped ? taken - p_.samples - p_.frames_skipped : 0;
    p_.frames_corrupt = corrupt;
    log_.update("samples", std::to_string(p_.samples));
    log_.update("frames_lost", std::to_string(p_.frames_lost));
    log_.update("frames_corrupt", std::to_string(p_.frames_corrupt));
    log_.update("frames_skipped", std::to_string(p_.frames_skipped));
    log_.update("frames_out_of_order", std::to_string(p_.frames_out_of_order));
  }

 private:
  void on_sample(const bp_sample& x, bool signed_imu) {
    // The column was named from the configuration: a sample flagged
    // otherwise is not written under it.
    const bool emf = (x.flags & BP_FLAG_DRIVER_ON) == 0 && (x.flags & BP_FLAG_EMF_A5) != 0;
    if (emf != emf_a5_) {
      emf_mismatch_ = true;
      return;
    }
    if (!have_first_) {
      tick_ = x.tick;
      enc_[0] = x.enc_left;
      enc_[1] = x.enc_right;
      have_first_ = true;
    } else {
      // A tick not ahead of the last row's (within half the 16-bit range)
      // is a frame repeated or overtaken on the line: t_s must increase,
      // so it is not a row (a sample overtaken is counted lost).
      const std::uint16_t gap = bp_tick_gap(last_tick_, x.tick);
      if (gap == 0 || gap >= 0x8000) {
        ++p_.frames_out_of_order;
        return;
      }
      tick_ += gap;
      enc_[0] += static_cast<std::int16_t>(x.enc_left - last_enc_[0]);
      enc_[1] += static_cast<std::int16_t>(x.enc_right - last_enc_[1]);
    }
    last_tick_ = x.tick;
    last_enc_[0] = x.enc_left;
    last_enc_[1] = x.enc_right;
    // A frame repeated on the line (its tick not ahead of the last row's)
    // is not a row: t_s must increase.
    if (p_.samples > 0 && tick_ <= last_row_tick_) return;
    last_row_tick_ = tick_;
    p_.t_s = static_cast<double>(tick_) * period_s_;
    auto imu = [signed_imu](std::uint16_t v) {
      return signed_imu ? static_cast<int>(static_cast<std::int16_t>(v)) : static_cast<int>(v);
    };
    log_.append(fmt::format("{:.6f},{},{},{},{:.6g},{:.6g},{},{},{},{}\n", p_.t_s, tick_, enc_[0],
                            enc_[1], x.duty_left / 255.0, x.duty_right / 255.0, imu(x.accel_x),
                            imu(x.accel_y), imu(x.gyro), x.flags));
    ++p_.samples;
  }

  StreamingLog& log_;
  CaptureProgress& p_;
  const bool emf_a5_;
  const double period_s_;
  bool have_first_ = false, finished_ = false, restarted_ = false, emf_mismatch_ = false;
  std::uint16_t last_tick_ = 0;
  std::int16_t last_enc_[2] = {0, 0};
  std::int64_t tick_ = 0, enc_[2] = {0, 0};
  std::int64_t last_row_tick_ = 0;
  std::uint64_t fw_ticks_ = 0;
  int error_code_ = 0;
};

std::string error_name(int code) {
  switch (code) {
    case BP_ERR_BAD_FRAME:
      return "a frame from the host failed its check";
    case BP_ERR_BAD_CONFIG:
      return "the configuration was refused";
    case BP_ERR_NOT_CONFIGURED:
      return "start before configure";
    case BP_ERR_HOST_SILENT:
      return "the host was silent too long (watchdog)";
    case BP_ERR_UNKNOWN_TYPE:
      return "unknown message type";
    case BP_ERR_BUSY:
      return "configure while running";
    case BP_ERR_IMU:
      return "the MPU-6050 stopped answering on I2C (check SDA on A4, SCL on A5, VCC, GND)";
    default:
      return fmt::format("error code {}", code);
  }
}

std::string number(double v) { return fmt::format("{}", v); }

// The MPU-6050's self-check as the firmware reported it (HELLO, BP_ERR_IMU).
std::string mpu6050_fault(const std::string& port, int status, int who_am_i) {
  const char* wiring =
      "check its wiring: SDA to A4, SCL to A5, VCC to 5 V (the module's regulator) or 3.3 V, "
      "GND to GND, AD0 to GND (address 0x68), and the SDA/SCL pull-ups (docs/firmware.md)";
  if (status == BP_IMU_WRONG_ID) {
    return fmt::format(
        "{}: the firmware's MPU-6050 is not one: WHO_AM_I (0x75) at I2C address 0x68 reads "
        "0x{:02x}, not 0x68; {}",
        port, who_am_i, wiring);
  }
  return fmt::format(
      "{}: the firmware's MPU-6050 does not answer at I2C address 0x68 (no acknowledge); {}", port,
      wiring);
}

// Data-sheet scales (RM-MPU-6000A: ACCEL_CONFIG AFS_SEL, GYRO_CONFIG FS_SEL).
std::uint8_t experiment_code(const std::string& experiment) {
  if (experiment == "drop-weight") return BP_EXP_DROP_WEIGHT;
  if (experiment == "torque-speed") return BP_EXP_TORQUE_SPEED;
  if (experiment == "imu") return BP_EXP_IMU;
  if (experiment == "swing") return BP_EXP_SWING;
  if (experiment == "free") return BP_EXP_FREE;
  if (experiment == "validation") return BP_EXP_VALIDATION;
  if (experiment == "servo") return BP_EXP_SERVO;
  throw Error(fmt::format("unknown experiment '{}'", experiment));
}

// One capture, phase by phase: handshake, configure, open the log, record,
// stop (salvaging the last frames), finish. Each phase throws boram::Error
// naming the link when the firmware does not do its part; from the start of
// the recording on, a run that goes wrong ends in an end state instead.
class CaptureSession {
 public:
  CaptureSession(ByteLink& link, const CaptureSetup& setup, const std::atomic<bool>& stop)
      : link_(link, stop), setup_(setup), stop_(stop) {}

  // 1. Handshake (repeated: a board may still be in its boot loader).
  void handshake(double handshake_s) {
    bp_message m{};
    link_.send(BP_HELLO_REQUEST);
    if (!link_.await(BP_HELLO, handshake_s, m, 0.5, BP_HELLO_REQUEST)) {
      if (stop_) {
        throw Error(fmt::format("{}: interrupted before the firmware answered", link_.name()),
                    ErrorKind::kDevice);
      }
      throw Error(
          fmt::format(
              "{}: the logging firmware did not answer within {} s; likely: the board is still in "
              "its boot loader after the reset that opening the port gives an Uno, a Nano or a "
              "Diecimila (try --handshake-timeout 6), firmware_logger is not flashed (boram-logger "
              "answers HELLO at once), or the baud rate is not the firmware's (--baud, BORAM_BAUD)",
              link_.name(), handshake_s),
          ErrorKind::kDevice);
    }
    hello_ = m.u.hello;
    if (hello_.protocol_version != BP_PROTOCOL_VERSION) {
      throw Error(
          fmt::format("{}: the firmware '{}' speaks protocol version {}, boram speaks {}",
                      link_.name(), hello_.name, hello_.protocol_version, BP_PROTOCOL_VERSION),
          ErrorKind::kDevice);
    }
    result_.firmware = fmt::format("{} ({}, {} Hz, protocol {})", hello_.name, hello_.mcu,
                                   hello_.f_cpu_hz, hello_.protocol_version);
    // Another boram firmware answers HELLO too, and then ignores the
    // configuration: name it, as gains --upload does the other way round.
    if (std::string(hello_.name).rfind("boram-logger", 0) != 0) {
      throw Error(
          fmt::format(
              "{}: the firmware is {}, not the logging firmware (flash firmware_logger to capture "
              "an experiment)",
              link_.name(), result_.firmware),
          ErrorKind::kDevice);
    }
    if (hello_.imu == BP_IMU_MPU6050 && hello_.imu_status != BP_IMU_OK) {
      throw Error(mpu6050_fault(link_.name(), hello_.imu_status, hello_.imu_who_am_i),
                  ErrorKind::kDevice);
    }
    if (hello_.imu == BP_IMU_MPU6050 && setup_.emf_a5) {
      throw Error(
          fmt::format(
              "{}: the firmware reads an MPU-6050, whose SCL is A5: it has no back-emf channel "
              "(emf_divider_gain needs the analog-IMU logger)",
              link_.name()),
          ErrorKind::kDevice);
    }
  }

  // 2. Configure: the schedule or the servo's controller first when the
  // experiment has one, then CONFIGURE, answered by CONFIGURED with the
  // sample period.
  void configure() {
    c_.experiment = experiment_code(setup_.experiment);
    c_.pwm = std::fabs(setup_.pwm_hz - 3921) < 10 ? BP_PWM_3921_HZ : BP_PWM_31370_HZ;
    if (setup_.emf_a5 && c_.experiment != BP_EXP_DROP_WEIGHT) {
      throw Error(fmt::format("the back-emf channel (A5) is for drop-weight runs, not {}",
                              setup_.experiment));
    }
    c_.options = setup_.emf_a5 ? BP_OPT_EMF_A5 : 0;
    c_.sample_rate_hz = static_cast<std::uint16_t>(std::lround(setup_.sample_rate_hz));
    const double rate = setup_.sample_rate_hz;
    auto ticks = [rate](double secs) {
      return static_cast<std::uint32_t>(std::llround(secs * rate));
    };
    c_.duration_ticks = ticks(setup_.duration_s);
    c_.step_ticks = ticks(setup_.step_s);
    c_.rest_ticks = ticks(setup_.rest_s);
    c_.watchdog_ms = static_cast<std::uint16_t>(setup_.watchdog_ms);
    if (c_.experiment == BP_EXP_VALIDATION) {
      send_schedule();
    } else {
      if (c_.experiment == BP_EXP_SERVO) send_servo();
      set_duties();
    }
    link_.send(BP_CONFIGURE, &c_);
    bp_message m{};
    if (!link_.await(BP_CONFIGURED, 1.0, m)) {
      throw Error(fmt::format("{}: no answer to the configuration", link_.name()),
                  ErrorKind::kDevice);
    }
    if (m.type == BP_ERROR) {
      if (servo_ && m.u.error.code == BP_ERR_UNKNOWN_TYPE) {
        throw Error(
            fmt::format(
                "{}: the firmware '{}' does not know the servo's controller frame: it predates the "
                "servo experiment (flash the current firmware_logger)",
                link_.name(), result_.firmware),
            ErrorKind::kDevice);
      }
      if (m.u.error.code == BP_ERR_IMU) {
        throw Error(mpu6050_fault(link_.name(), m.u.error.detail, hello_.imu_who_am_i),
                    ErrorKind::kDevice);
      }
      throw Error(fmt::format("{}: the firmware refused the configuration: {}", link_.name(),
                              error_name(m.u.error.code)),
                  ErrorKind::kDevice);
    }
    period_s_ = static_cast<double>(m.u.configured.period_cycles) / hello_.f_cpu_hz;
  }

  // 3. The log: metadata first, counters patched in place later.
  void open_log(const std::string& out_path) {
    log_.emplace(out_path, setup_.replace_existing);
    result_.backup = log_->backup();
    StreamingLog& log = *log_;
    log.meta("format", std::string(kLogFormat));
    log.meta("experiment", setup_.experiment);
    log.meta("encoder_cpr", std::to_string(setup_.encoder_cpr));
    log.meta("sample_period_s", fmt::format("{:.9g}", period_s_));
    log.meta("sample_rate_hz", number(setup_.sample_rate_hz));
    log.meta("supply_V", number(setup_.supply_V));
    log.meta("pwm_hz", number(setup_.pwm_hz));
    if (!setup_.duties.empty()) {
      std::string d;
      for (std::size_t i = 0; i < setup_.duties.size(); ++i) {
        const int duty = schedule_.empty() ? c_.duties[i] : schedule_[i].duty;
        d += (i ? "," : "") + fmt::format("{:.6g}", duty / 255.0);
      }
      log.meta("duties", d);
    }
    if (!schedule_.empty()) {
      // The segments as the firmware runs them: whole samples.
      std::string d;
      for (std::size_t i = 0; i < schedule_.size(); ++i) {
        d += (i ? "," : "") + fmt::format("{:.9g}", schedule_[i].ticks * period_s_);
      }
      log.meta("segment_s", d);
    }
    if (servo_) {
      log.meta("controller", controller_text(setup_.controller));
      log.meta("step_rad", fmt::format("{:.9g}", firmware_step_rad(*servo_, setup_.encoder_cpr)));
    }
    if (setup_.step_s > 0) log.meta("step_s", number(setup_.step_s));
    if (c_.experiment == BP_EXP_TORQUE_SPEED) log.meta("rest_s", number(setup_.rest_s));
    if (setup_.duration_s > 0) log.meta("duration_s", number(setup_.duration_s));
    for (const auto& [k, v] : setup_.extra_metadata) log.meta(k, v);
    log.meta("firmware", result_.firmware);
    // The sensor behind accel_x, accel_y and gyro (docs/formats.md, "IMU").
    if (hello_.imu == BP_IMU_MPU6050) {
      log.meta("imu", "mpu6050");
      log.meta("imu_accel_lsb_per_g", number(bk_mpu6050_accel_lsb_per_g(hello_.imu_accel_afs_sel)));
      log.meta("imu_gyro_lsb_per_deg_s",
               number(bk_mpu6050_gyro_lsb_per_deg_s(hello_.imu_gyro_fs_sel)));
      log.meta("imu_rate_hz", number(hello_.imu_rate_hz));
      log.meta("imu_axes", "accel_x ACCEL_XOUT, accel_y ACCEL_YOUT, gyro GYRO_ZOUT");
    } else {
      log.meta("imu", "adxl203+adxrs300");
    }
    log.meta("port", link_.name());
    log.patchable("samples", "0");
    log.patchable("frames_lost", "0");
    log.patchable("frames_corrupt", "0");
    log.patchable("frames_skipped", "0");
    log.patchable("frames_out_of_order", "0");
    log.patchable("end", "running");
    // With BP_OPT_EMF_A5 the samples' third ADC field is A5, not A3.
    log.append(
        fmt::format("t_s,seq,enc_left,enc_right,duty_left,duty_right,accel_x,accel_y,{},flags\n",
                    setup_.emf_a5 ? "emf_adc" : "gyro"));
    log.flush();
    recorder_.emplace(log, result_.progress, setup_.emf_a5, period_s_);
  }

  // 4. Start and record until the run ends; returns how.
  CaptureEnd record(const std::function<void(const CaptureProgress&)>& progress) {
    corrupt_before_ = link_.corrupt();
    start_ = Clock::now();
    link_.send(BP_START);
    auto last_ping = Clock::now(), last_flush = Clock::now(), last_progress = Clock::now();
    link_.restart_silence();
    std::optional<CaptureEnd> end;
    while (!end) {
      link_.poll(10, on_message());
      if (seconds_since(last_flush) >= 0.05) {
        flush();
        last_flush = Clock::now();
      }
      end = end_now();
      // Keep the firmware's watchdog (1 s of firmware time) fed with a wide
      // margin even when boram-simrig runs the firmware ~10x faster than real
      // time: a ping every 20 ms of wall time.
      if (seconds_since(last_ping) >= 0.02) {
        link_.send(BP_PING);
        last_ping = Clock::now();
      }
      if (progress && seconds_since(last_progress) >= 1.0) {
        result_.progress.wall_s = seconds_since(start_);
        progress(result_.progress);
        last_progress = Clock::now();
      }
    }
    return *end;
  }

  // 5. Stop: the motors off, and the last frames in. Returns the end state,
  // `end` unless the STOP's answer shows that a silence was a reset.
  CaptureEnd stop_run(CaptureEnd end) {
    const RunRecorder& r = *recorder_;
    if (link_.gone() || r.finished() || r.restarted()) return end;
    link_.send(BP_STOP);
    const auto ts = Clock::now();
    while (!r.finished() && !r.restarted() && !link_.gone() && seconds_since(ts) < 1.0) {
      link_.poll(20, on_message());
      if (!r.finished() && !r.restarted() && seconds_since(ts) > 0.3) link_.send(BP_STOP);
    }
    // A silence that was a reset: the firmware answers the STOP, but with
    // the sample count of the run it knows since (0), not of ours.
    if (r.restarted() && end == CaptureEnd::kSilent) return CaptureEnd::kFirmwareReset;
    return end;
  }

  // The log's last rows, counters and end state; the result.
  CaptureResult finish(CaptureEnd end,
                       const std::function<void(const CaptureProgress&)>& progress) {
    const RunRecorder& r = *recorder_;
    flush();
    result_.firmware_error = r.error_code();
    if (r.error_code() != 0) result_.firmware_error_text = error_name(r.error_code());
    if (r.emf_mismatch()) {
      result_.firmware_error_text = setup_.emf_a5 ? "samples without the A5 (back-emf) flag"
                                                  : "samples flagged A5 (back-emf) unasked";
    }
    log_->update("end", capture_end_name(end));
    result_.end = end;
    result_.progress.wall_s = seconds_since(start_);
    if (progress) progress(result_.progress);
    return result_;
  }

 private:
  // Validation: the schedule goes first, BP_SCHEDULE_CHUNK segments a frame;
  // the CONFIGURE after it is refused unless every segment arrived.
  void send_schedule() {
    if (setup_.segment_s.size() != setup_.duties.size() || setup_.duties.empty()) {
      throw Error(fmt::format("a validation run needs one segment_s per duty ({} for {})",
                              setup_.segment_s.size(), setup_.duties.size()));
    }
    const std::vector<std::uint16_t> n = segment_ticks(setup_.segment_s, setup_.sample_rate_hz);
    for (std::size_t i = 0; i < n.size(); ++i) {
      schedule_.push_back({static_cast<std::int16_t>(duty_to_firmware(setup_.duties[i])), n[i]});
    }
    c_.n_duties = static_cast<std::uint8_t>(schedule_.size());
    for (std::size_t first = 0; first < schedule_.size(); first += BP_SCHEDULE_CHUNK) {
      bp_message frame{};
      frame.type = BP_SCHEDULE;
      frame.u.schedule.first = static_cast<std::uint8_t>(first);
      const std::size_t count = std::min<std::size_t>(BP_SCHEDULE_CHUNK, schedule_.size() - first);
      frame.u.schedule.count = static_cast<std::uint8_t>(count);
      for (std::size_t i = 0; i < count; ++i) frame.u.schedule.segments[i] = schedule_[first + i];
      link_.send(frame);
    }
  }

  // Servo: the controller goes first; the CONFIGURE after it is refused
  // unless it arrived (or when the firmware finds it invalid: BP_ERROR).
  void send_servo() {
    bp_message frame{};
    frame.type = BP_SERVO;
    frame.u.servo =
        firmware_servo(setup_.controller, setup_.step_rad, setup_.supply_V, setup_.encoder_cpr);
    servo_ = frame.u.servo;
    link_.send(frame);
  }

  void set_duties() {
    if (setup_.duties.size() > BP_MAX_DUTIES) {
      throw Error(fmt::format("{} duties: the firmware takes at most {}", setup_.duties.size(),
                              BP_MAX_DUTIES));
    }
    c_.n_duties = static_cast<std::uint8_t>(setup_.duties.size());
    for (std::size_t i = 0; i < setup_.duties.size(); ++i) {
      c_.duties[i] = static_cast<std::int16_t>(duty_to_firmware(setup_.duties[i]));
    }
  }

  std::function<void(const bp_message&)> on_message() {
    return [this](const bp_message& m) { recorder_->on_message(m); };
  }

  // The buffered rows written, and the counters.
  void flush() {
    log_->flush();
    recorder_->update_counters(link_.corrupt() - corrupt_before_);
  }

  // The end state the run has reached, if any: what the firmware said first,
  // then the link, the user, and a silence of 3 s.
  std::optional<CaptureEnd> end_now() const {
    const RunRecorder& r = *recorder_;
    if (r.emf_mismatch()) return CaptureEnd::kFirmwareError;
    if (r.restarted()) return CaptureEnd::kFirmwareReset;
    if (r.finished()) return r.error_code() != 0 ? CaptureEnd::kFirmwareError : CaptureEnd::kDone;
    if (r.error_code() != 0) return CaptureEnd::kFirmwareError;
    if (link_.gone()) return CaptureEnd::kPortLost;
    if (stop_) return CaptureEnd::kInterrupted;
    if (link_.silent_s() > 3.0) return CaptureEnd::kSilent;
    return std::nullopt;
  }

  FirmwareLink link_;
  const CaptureSetup& setup_;
  const std::atomic<bool>& stop_;
  CaptureResult result_;
  bp_hello hello_{};
  bp_configure c_{};
  std::vector<bp_segment> schedule_;
  std::optional<bp_servo> servo_;
  double period_s_ = 0;
  std::optional<StreamingLog> log_;
  std::optional<RunRecorder> recorder_;
  std::uint64_t corrupt_before_ = 0;
  Clock::time_point start_ = Clock::now();
};

}  // namespace

const char* capture_end_name(CaptureEnd end) {
  switch (end) {
    case CaptureEnd::kDone:
      return "done";
    case CaptureEnd::kInterrupted:
      return "interrupted";
    case CaptureEnd::kPortLost:
      return "port-lost";
    case CaptureEnd::kFirmwareError:
      return "firmware-error";
    case CaptureEnd::kSilent:
      return "silent";
    case CaptureEnd::kFirmwareReset:
      return "firmware-reset";
  }
  return "?";
}

int duty_to_firmware(double duty) {
  const double d = std::fmax(-1.0, std::fmin(1.0, duty));
  return static_cast<int>(std::lround(d * 255.0));
}

std::vector<std::uint16_t> segment_ticks(const std::vector<double>& segment_s,
                                         double sample_rate_hz) {
  if (segment_s.size() > BP_MAX_SEGMENTS) {
    throw Error(fmt::format("{} segments: the firmware takes at most {}", segment_s.size(),
                            BP_MAX_SEGMENTS));
  }
  std::vector<std::uint16_t> out;
  double end_s = 0;
  long long start = 0;
  for (std::size_t i = 0; i < segment_s.size(); ++i) {
    end_s += segment_s[i];
    const long long end = std::llround(end_s * sample_rate_hz);
    const long long n = end - start;
    if (n < 1 || n > static_cast<long long>(BP_MAX_SEGMENT_TICKS)) {
      throw Error(
          fmt::format("segment {} ({} s) is {} samples at {} Hz: the firmware takes 1 to "
                      "{}",
                      i + 1, segment_s[i], n, sample_rate_hz, BP_MAX_SEGMENT_TICKS));
    }
    out.push_back(static_cast<std::uint16_t>(n));
    start = end;
  }
  return out;
}

CaptureResult run_capture(ByteLink& link, const CaptureSetup& setup, const std::string& out_path,
                          const std::atomic<bool>& stop,
                          const std::function<void(const CaptureProgress&)>& progress,
                          double handshake_s) {
  if (!(setup.encoder_cpr > 0) || !(std::isfinite(setup.supply_V) && setup.supply_V > 0)) {
    throw Error(fmt::format(
        "the capture needs the encoder's counts per revolution and the motor supply for the log "
        "(got encoder_cpr = {}, supply_V = {})",
        setup.encoder_cpr, setup.supply_V));
  }
  CaptureSession session(link, setup, stop);
  session.handshake(handshake_s);
  session.configure();
  session.open_log(out_path);
  const CaptureEnd end = session.stop_run(session.record(progress));
  return session.finish(end, progress);
}

}  // namespace boram
