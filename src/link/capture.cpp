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
#include "formats/log.hpp"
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
  explicit StreamingLog(const std::string& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) {
      throw Error(fmt::format("{}: cannot write the log: {}", path, std::strerror(errno)));
    }
  }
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
  std::string path_;
  int fd_ = -1;
  std::size_t offset_ = 0;
  std::string pending_;
  std::map<std::string, std::pair<std::size_t, std::size_t>> patch_;
};

class Session {
 public:
  Session(ByteLink& link, const std::atomic<bool>& stop) : link_(link), stop_(stop) {
    bp_reader_init(&reader_);
  }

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

  // Waits for a message of `type` (or an ERROR); nullopt-like: returns false.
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

  ByteLink& link_;
  const std::atomic<bool>& stop_;
  bp_reader reader_{};
  std::uint8_t seq_ = 0;
  bool gone_ = false;
  std::uint64_t corrupt_ = 0;
  Clock::time_point last_byte_ = Clock::now();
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
    default:
      return fmt::format("error code {}", code);
  }
}

std::string number(double v) { return fmt::format("{}", v); }

}  // namespace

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
  Session s(link, stop);
  CaptureResult result;

  // 1. Handshake (repeated: a board may still be in its boot loader).
  bp_message m{};
  s.send(BP_HELLO_REQUEST);
  if (!s.await(BP_HELLO, handshake_s, m, 0.5, BP_HELLO_REQUEST)) {
    if (stop) throw Error(fmt::format("{}: interrupted before the firmware answered", link.name()));
    throw Error(fmt::format(
        "{}: the logging firmware did not answer within {} s (is firmware_logger flashed, and "
        "is the baud rate right?)",
        link.name(), handshake_s));
  }
  const bp_hello hello = m.u.hello;
  if (hello.protocol_version != BP_PROTOCOL_VERSION) {
    throw Error(fmt::format("{}: the firmware '{}' speaks protocol version {}, boram speaks {}",
                            link.name(), hello.name, hello.protocol_version, BP_PROTOCOL_VERSION));
  }
  result.firmware = fmt::format("{} ({}, {} Hz, protocol {})", hello.name, hello.mcu,
                                hello.f_cpu_hz, hello.protocol_version);
  // Another boram firmware answers HELLO too, and then ignores the
  // configuration: name it, as gains --upload does the other way round.
  if (std::string(hello.name).rfind("boram-logger", 0) != 0) {
    throw Error(fmt::format(
        "{}: the firmware is {}, not the logging firmware (flash firmware_logger to capture "
        "an experiment)",
        link.name(), result.firmware));
  }

  // 2. Configure.
  bp_configure c{};
  if (setup.experiment == "drop-weight")
    c.experiment = BP_EXP_DROP_WEIGHT;
  else if (setup.experiment == "torque-speed")
    c.experiment = BP_EXP_TORQUE_SPEED;
  else if (setup.experiment == "imu")
    c.experiment = BP_EXP_IMU;
  else if (setup.experiment == "swing")
    c.experiment = BP_EXP_SWING;
  else if (setup.experiment == "free")
    c.experiment = BP_EXP_FREE;
  else if (setup.experiment == "validation")
    c.experiment = BP_EXP_VALIDATION;
  else if (setup.experiment == "servo")
    c.experiment = BP_EXP_SERVO;
  else
    throw Error(fmt::format("unknown experiment '{}'", setup.experiment));
  c.pwm = std::fabs(setup.pwm_hz - 3921) < 10 ? BP_PWM_3921_HZ : BP_PWM_31370_HZ;
  if (setup.emf_a5 && c.experiment != BP_EXP_DROP_WEIGHT) {
    throw Error(
        fmt::format("the back-emf channel (A5) is for drop-weight runs, not {}", setup.experiment));
  }
  c.options = setup.emf_a5 ? BP_OPT_EMF_A5 : 0;
  c.sample_rate_hz = static_cast<std::uint16_t>(std::lround(setup.sample_rate_hz));
  const double rate = setup.sample_rate_hz;
  auto ticks = [rate](double secs) {
    return static_cast<std::uint32_t>(std::llround(secs * rate));
  };
  c.duration_ticks = ticks(setup.duration_s);
  c.step_ticks = ticks(setup.step_s);
  c.rest_ticks = ticks(setup.rest_s);
  c.watchdog_ms = static_cast<std::uint16_t>(setup.watchdog_ms);
  // Validation: the schedule goes first, BP_SCHEDULE_CHUNK segments a frame;
  // the CONFIGURE after it is refused unless every segment arrived.
  std::vector<bp_segment> schedule;
  std::optional<bp_servo> servo;
  if (c.experiment == BP_EXP_VALIDATION) {
    if (setup.segment_s.size() != setup.duties.size() || setup.duties.empty()) {
      throw Error(fmt::format("a validation run needs one segment_s per duty ({} for {})",
                              setup.segment_s.size(), setup.duties.size()));
    }
    const std::vector<std::uint16_t> n = segment_ticks(setup.segment_s, rate);
    for (std::size_t i = 0; i < n.size(); ++i) {
      schedule.push_back({static_cast<std::int16_t>(duty_to_firmware(setup.duties[i])), n[i]});
    }
    c.n_duties = static_cast<std::uint8_t>(schedule.size());
    for (std::size_t first = 0; first < schedule.size(); first += BP_SCHEDULE_CHUNK) {
      bp_message frame{};
      frame.type = BP_SCHEDULE;
      frame.u.schedule.first = static_cast<std::uint8_t>(first);
      const std::size_t count = std::min<std::size_t>(BP_SCHEDULE_CHUNK, schedule.size() - first);
      frame.u.schedule.count = static_cast<std::uint8_t>(count);
      for (std::size_t i = 0; i < count; ++i) frame.u.schedule.segments[i] = schedule[first + i];
      s.send(frame);
    }
  } else {
    if (c.experiment == BP_EXP_SERVO) {
      // The controller goes first; the CONFIGURE after it is refused unless
      // it arrived (or when the firmware finds it invalid: BP_ERROR).
      bp_message frame{};
      frame.type = BP_SERVO;
      frame.u.servo =
          firmware_servo(setup.controller, setup.step_rad, setup.supply_V, setup.encoder_cpr);
      servo = frame.u.servo;
      s.send(frame);
    }
    if (setup.duties.size() > BP_MAX_DUTIES) {
      throw Error(fmt::format("{} duties: the firmware takes at most {}", setup.duties.size(),
                              BP_MAX_DUTIES));
    }
    c.n_duties = static_cast<std::uint8_t>(setup.duties.size());
    for (std::size_t i = 0; i < setup.duties.size(); ++i) {
      c.duties[i] = static_cast<std::int16_t>(duty_to_firmware(setup.duties[i]));
    }
  }
  s.send(BP_CONFIGURE, &c);
  if (!s.await(BP_CONFIGURED, 1.0, m)) {
    throw Error(fmt::format("{}: no answer to the configuration", link.name()));
  }
  if (m.type == BP_ERROR) {
    if (servo && m.u.error.code == BP_ERR_UNKNOWN_TYPE) {
      throw Error(fmt::format(
          "{}: the firmware '{}' does not know the servo's controller frame: it predates the "
          "servo experiment (flash the current firmware_logger)",
          link.name(), result.firmware));
    }
    throw Error(fmt::format("{}: the firmware refused the configuration: {}", link.name(),
                            error_name(m.u.error.code)));
  }
  const std::uint32_t period_cycles = m.u.configured.period_cycles;
  const double period_s = static_cast<double>(period_cycles) / hello.f_cpu_hz;

  // 3. The log: metadata first, counters patched in place later.
  StreamingLog log(out_path);
  log.meta("format", std::string(kLogFormat));
  log.meta("experiment", setup.experiment);
  log.meta("encoder_cpr", std::to_string(setup.encoder_cpr));
  log.meta("sample_period_s", fmt::format("{:.9g}", period_s));
  log.meta("sample_rate_hz", number(setup.sample_rate_hz));
  log.meta("supply_V", number(setup.supply_V));
  log.meta("pwm_hz", number(setup.pwm_hz));
  if (!setup.duties.empty()) {
    std::string d;
    for (std::size_t i = 0; i < setup.duties.size(); ++i) {
      const int duty = schedule.empty() ? c.duties[i] : schedule[i].duty;
      d += (i ? "," : "") + fmt::format("{:.6g}", duty / 255.0);
    }
    log.meta("duties", d);
  }
  if (!schedule.empty()) {
    // The segments as the firmware runs them: whole samples.
    std::string d;
    for (std::size_t i = 0; i < schedule.size(); ++i) {
      d += (i ? "," : "") + fmt::format("{:.9g}", schedule[i].ticks * period_s);
    }
    log.meta("segment_s", d);
  }
  if (servo) {
    log.meta("controller", controller_text(setup.controller));
    log.meta("step_rad", fmt::format("{:.9g}", firmware_step_rad(*servo, setup.encoder_cpr)));
  }
  if (setup.step_s > 0) log.meta("step_s", number(setup.step_s));
  if (c.experiment == BP_EXP_TORQUE_SPEED) log.meta("rest_s", number(setup.rest_s));
  if (setup.duration_s > 0) log.meta("duration_s", number(setup.duration_s));
  for (const auto& [k, v] : setup.extra_metadata) log.meta(k, v);
  log.meta("firmware", result.firmware);
  log.meta("port", link.name());
  log.patchable("samples", "0");
  log.patchable("frames_lost", "0");
  log.patchable("frames_corrupt", "0");
  log.patchable("frames_skipped", "0");
  log.patchable("frames_out_of_order", "0");
  log.patchable("end", "running");
  // With BP_OPT_EMF_A5 the samples' third ADC field is A5, not A3.
  log.append(
      fmt::format("t_s,seq,enc_left,enc_right,duty_left,duty_right,accel_x,accel_y,{},flags\n",
                  setup.emf_a5 ? "emf_adc" : "gyro"));
  log.flush();

  // 4. Start and record.
  CaptureProgress& p = result.progress;
  const std::uint64_t corrupt_before = s.corrupt_;
  bool have_first = false, finished = false, restarted = false;
  std::uint16_t last_tick = 0;
  std::int16_t last_enc[2] = {0, 0};
  std::int64_t tick = 0, enc[2] = {0, 0};
  std::uint64_t fw_ticks = 0;
  int error_code = 0;
  std::int64_t last_row_tick = 0;
  bool emf_mismatch = false;
  auto on_message = [&](const bp_message& msg) {
    if (msg.type == BP_SAMPLE) {
      const bp_sample& x = msg.u.sample;
      // The column was named from the configuration: a sample flagged
      // otherwise is not written under it.
      const bool emf = (x.flags & BP_FLAG_DRIVER_ON) == 0 && (x.flags & BP_FLAG_EMF_A5) != 0;
      if (emf != setup.emf_a5) {
        emf_mismatch = true;
        return;
      }
      if (!have_first) {
        tick = x.tick;
        enc[0] = x.enc_left;
        enc[1] = x.enc_right;
        have_first = true;
      } else {
        // A tick not ahead of the last row's (within half the 16-bit range)
        // is a frame repeated or overtaken on the line: t_s must increase,
        // so it is not a row (a sample overtaken is counted lost).
        const std::uint16_t gap = bp_tick_gap(last_tick, x.tick);
        if (gap == 0 || gap >= 0x8000) {
          ++p.frames_out_of_order;
          return;
        }
        tick += gap;
        enc[0] += static_cast<std::int16_t>(x.enc_left - last_enc[0]);
        enc[1] += static_cast<std::int16_t>(x.enc_right - last_enc[1]);
      }
      last_tick = x.tick;
      last_enc[0] = x.enc_left;
      last_enc[1] = x.enc_right;
      // A frame repeated on the line (its tick not ahead of the last row's)
      // is not a row: t_s must increase.
      if (p.samples > 0 && tick <= last_row_tick) return;
      last_row_tick = tick;
      p.t_s = static_cast<double>(tick) * period_s;
      log.append(fmt::format("{:.6f},{},{},{},{:.6g},{:.6g},{},{},{},{}\n", p.t_s, tick, enc[0],
                             enc[1], x.duty_left / 255.0, x.duty_right / 255.0, x.accel_x,
                             x.accel_y, x.gyro, x.flags));
      ++p.samples;
    } else if (msg.type == BP_OVERRUN) {
      p.frames_skipped = msg.u.overrun.total_skipped;
    } else if (msg.type == BP_FINISHED) {
      // Fewer samples taken than rows received: the firmware restarted (a
      // reset mid-run) and answers the STOP of a run it no longer knows.
      if (have_first && msg.u.finished.ticks < static_cast<std::uint64_t>(tick) + 1) {
        restarted = true;
      } else {
        finished = true;
        fw_ticks = msg.u.finished.ticks;
      }
    } else if (msg.type == BP_ERROR) {
      error_code = msg.u.error.code;
    }
  };
  auto update_counters = [&]() {
    const std::uint64_t taken =
        finished ? fw_ticks : (have_first ? static_cast<std::uint64_t>(tick) + 1 : 0);
    p.frames_lost = taken > p.samples + p.frames_skipped ? taken - p.samples - p.frames_skipped : 0;
    p.frames_corrupt = s.corrupt_ - corrupt_before;
    log.update("samples", std::to_string(p.samples));
    log.update("frames_lost", std::to_string(p.frames_lost));
    log.update("frames_corrupt", std::to_string(p.frames_corrupt));
    log.update("frames_skipped", std::to_string(p.frames_skipped));
    log.update("frames_out_of_order", std::to_string(p.frames_out_of_order));
  };

  const auto t0 = Clock::now();
  s.send(BP_START);
  auto last_ping = Clock::now(), last_flush = Clock::now(), last_progress = Clock::now();
  s.last_byte_ = Clock::now();
  std::string end;
  while (end.empty()) {
    s.poll(10, on_message);
    if (seconds_since(last_flush) >= 0.05) {
      log.flush();
      update_counters();
      last_flush = Clock::now();
    }
    if (emf_mismatch)
      end = "firmware-error";
    else if (restarted)
      end = "firmware-reset";
    else if (finished)
      end = error_code != 0 ? "firmware-error" : "done";
    else if (error_code != 0)
      end = "firmware-error";
    else if (s.gone_)
      end = "port-lost";
    else if (stop)
      end = "interrupted";
    else if (seconds_since(s.last_byte_) > 3.0)
      end = "silent";
    // Keep the firmware's watchdog (1 s of firmware time) fed with a wide
    // margin even when boram-simrig runs the firmware ~10x faster than real
    // time: a ping every 20 ms of wall time.
    if (seconds_since(last_ping) >= 0.02) {
      s.send(BP_PING);
      last_ping = Clock::now();
    }
    if (progress && seconds_since(last_progress) >= 1.0) {
      p.wall_s = seconds_since(t0);
      progress(p);
      last_progress = Clock::now();
    }
  }
  // 5. Stop: the motors off, and the last frames in.
  if (!s.gone_ && !finished && !restarted) {
    s.send(BP_STOP);
    const auto ts = Clock::now();
    while (!finished && !restarted && !s.gone_ && seconds_since(ts) < 1.0) {
      s.poll(20, on_message);
      if (!finished && !restarted && seconds_since(ts) > 0.3) s.send(BP_STOP);
    }
    // A silence that was a reset: the firmware answers the STOP, but with
    // the sample count of the run it knows since (0), not of ours.
    if (restarted && end == "silent") end = "firmware-reset";
  }
  log.flush();
  update_counters();
  result.firmware_error = error_code;
  if (error_code != 0) result.firmware_error_text = error_name(error_code);
  if (emf_mismatch) {
    result.firmware_error_text = setup.emf_a5 ? "samples without the A5 (back-emf) flag"
                                              : "samples flagged A5 (back-emf) unasked";
  }
  log.update("end", end);
  result.end = end;
  p.wall_s = seconds_since(t0);
  if (progress) progress(p);
  return result;
}

}  // namespace boram
