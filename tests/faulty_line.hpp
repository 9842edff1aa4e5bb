// A faulty serial line for the tests (docs/reliability.md, "A faulty serial
// line"): a relay between boram-simrig's pseudo-terminal and a second
// pseudo-terminal of its own, linked at a path, that `boram capture` opens as
// its port. Bytes from the host go to the firmware untouched; bytes from the
// firmware go to the host through a seeded, scripted schedule of faults:
// dropped bytes, flipped bits, a chunk sent twice, two chunks swapped, a
// burst of garbage, a stall, the port vanishing (the relay closes its pty
// and removes the link) and a firmware reset (a callback: the test sends
// boram-simrig SIGUSR1).
//
// The relay keeps both streams: every byte the firmware sent, and every
// byte it wrote to the host, with the time it wrote it. What the host must
// have seen is worked out from those two (line_truth in
// tests/faulty_line_test.cpp), not from boram's own code.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <deque>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "onboard/boram_protocol.h"

namespace boram::testing {

enum class LineFault {
  kDropBytes,  // `count` bytes of the next 19 (a sample frame's length) left out
  kFlipBits,   // `count` bits of the next 19 bytes inverted
  kDuplicate,  // the next `count` bytes sent twice
  kReorder,    // the next `count` bytes sent after the `count2` that follow them
  kGarbage,    // `count` random bytes (0x00 included) inserted
  kStall,      // nothing written to the host for `stall_s` seconds
  kVanish,     // the host's port disappears: the pty closed, its link removed
  kReset,      // the firmware resets (the relay calls its on_reset callback)
};

inline const char* fault_name(LineFault f) {
  switch (f) {
    case LineFault::kDropBytes:
      return "dropped bytes";
    case LineFault::kFlipBits:
      return "flipped bits";
    case LineFault::kDuplicate:
      return "duplicated chunks";
    case LineFault::kReorder:
      return "reordered chunks";
    case LineFault::kGarbage:
      return "garbage bursts";
    case LineFault::kStall:
      return "stall";
    case LineFault::kVanish:
      return "port vanishing";
    case LineFault::kReset:
      return "firmware reset";
  }
  return "?";
}

// One fault of the script: applied to the firmware->host stream `offset`
// bytes after the end of the sample frame whose tick is `after_tick`.
struct ScheduledFault {
  std::uint16_t after_tick = 0;
  LineFault kind = LineFault::kDropBytes;
  int offset = 0;
  int count = 1;
  int count2 = 0;
  double stall_s = 0;
};

// `n` faults of one kind at distinct ticks in [first_tick, last_tick], at
// least 20 samples apart, each at a random byte of the frame that follows,
// with random sizes (the ranges below), from `seed`.
inline std::vector<ScheduledFault> random_faults(LineFault kind, int n, std::uint32_t seed,
                                                 int first_tick, int last_tick) {
  std::mt19937 rng(seed);
  std::vector<int> ticks;
  const int span = (last_tick - first_tick) / n;
  for (int i = 0; i < n; ++i) {
    const int lo = first_tick + i * span;
    ticks.push_back(std::uniform_int_distribution<int>(lo, lo + std::max(0, span - 20))(rng));
  }
  std::vector<ScheduledFault> out;
  for (int t : ticks) {
    ScheduledFault f;
    f.after_tick = static_cast<std::uint16_t>(t);
    f.kind = kind;
    f.offset = std::uniform_int_distribution<int>(0, BP_SAMPLE_WIRE_BYTES - 1)(rng);
    auto pick = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
    switch (kind) {
      case LineFault::kDropBytes:
      case LineFault::kFlipBits:
        f.count = pick(1, 3);
        break;
      case LineFault::kDuplicate:
        f.count = pick(5, 80);
        break;
      case LineFault::kReorder:
        f.count = pick(5, 60);
        f.count2 = pick(5, 60);
        break;
      case LineFault::kGarbage:
        f.count = pick(1, 64);
        break;
      default:
        break;
    }
    out.push_back(f);
  }
  return out;
}

class FaultyLine {
 public:
  using Clock = std::chrono::steady_clock;

  // Opens `firmware_port` (boram-simrig's link), creates the host's pty
  // linked at `link` and starts relaying. `seed` draws the positions of
  // dropped bytes and flipped bits and the garbage. error() is non-empty if
  // setting up failed.
  FaultyLine(const std::string& firmware_port, const std::string& link,
             std::vector<ScheduledFault> faults, std::uint32_t seed,
             std::function<void()> on_reset = {})
      : link_(link), faults_(std::move(faults)), rng_(seed), on_reset_(std::move(on_reset)) {
    fw_ = ::open(firmware_port.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fw_ < 0) {
      error_ = firmware_port + ": " + std::strerror(errno);
      return;
    }
    raw(fw_);
    // O_CLOEXEC everywhere: `boram capture`, forked by the test, must not
    // hold the relay's pty open (the port could then never vanish).
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0) {
      error_ = std::string("posix_openpt: ") + std::strerror(errno);
      return;
    }
    const std::string slave_name = ::ptsname(master_);
    // A slave descriptor of our own: the master never reads EIO while the
    // host's port is closed, and it tells how much the host has not read.
    slave_ = ::open(slave_name.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
    raw(slave_);
    ::fcntl(master_, F_SETFL, ::fcntl(master_, F_GETFL) | O_NONBLOCK);
    ::unlink(link_.c_str());
    if (::symlink(slave_name.c_str(), link_.c_str()) != 0) {
      error_ = link_ + ": " + std::strerror(errno);
      return;
    }
    thread_ = std::thread([this] { run(); });
  }
  ~FaultyLine() { stop(); }
  FaultyLine(const FaultyLine&) = delete;
  FaultyLine& operator=(const FaultyLine&) = delete;

  const std::string& error() const { return error_; }

  // Ends the relay (the host's port goes too). The records below are to be
  // read after this.
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    close_host_port();
    if (fw_ >= 0) ::close(fw_);
    fw_ = -1;
  }

  // Every byte the firmware sent, in order.
  const std::vector<std::uint8_t>& from_firmware() const { return from_fw_; }
  // The bytes written to the host up to time `t` (a write counts from the
  // moment it began), in order.
  std::vector<std::uint8_t> to_host_before(Clock::time_point t) const {
    std::size_t n = 0;
    for (const auto& [end, when] : writes_) {
      if (when > t) break;
      n = end;
    }
    return {to_host_.begin(), to_host_.begin() + static_cast<std::ptrdiff_t>(n)};
  }
  // Faults applied (those whose frame never came are not).
  int faults_applied() const { return applied_; }
  bool vanished() const { return vanished_; }

 private:
  static void raw(int fd) {
    termios t{};
    if (::tcgetattr(fd, &t) != 0) return;
    ::cfmakeraw(&t);
    ::tcsetattr(fd, TCSANOW, &t);
  }

  void close_host_port() {
    if (master_ >= 0) ::close(master_);
    if (slave_ >= 0) ::close(slave_);
    master_ = slave_ = -1;
    ::unlink(link_.c_str());
  }

  void run() {
    std::uint8_t buf[4096];
    while (!stop_) {
      pollfd p[2] = {{fw_, POLLIN, 0}, {master_, POLLIN, 0}};
      ::poll(p, master_ >= 0 ? 2 : 1, 2);
      // Firmware -> relay: read at once, always (boram-simrig drops what
      // its pty cannot take).
      for (;;) {
        const ssize_t n = ::read(fw_, buf, sizeof buf);
        if (n <= 0) break;
        for (ssize_t i = 0; i < n; ++i) take_from_firmware(buf[i]);
      }
      // Host -> firmware: untouched.
      if (master_ >= 0) {
        for (;;) {
          const ssize_t n = ::read(master_, buf, sizeof buf);
          if (n <= 0) break;
          to_fw_.insert(to_fw_.end(), buf, buf + n);
        }
      }
      while (!to_fw_.empty()) {
        const ssize_t n = ::write(fw_, to_fw_.data(), to_fw_.size());
        if (n <= 0) break;
        to_fw_.erase(to_fw_.begin(), to_fw_.begin() + n);
      }
      process();
      write_to_host();
    }
  }

  // Keeps the byte, finds the frame boundaries and arms the faults that
  // follow a sample frame.
  void take_from_firmware(std::uint8_t b) {
    from_fw_.push_back(b);
    in_.push_back(b);
    if (b != 0) {
      frame_.push_back(b);
      return;
    }
    bp_message m;
    if (!frame_.empty() && bp_decode(frame_.data(), frame_.size(), &m) == 1 &&
        m.type == BP_SAMPLE) {
      for (const ScheduledFault& f : faults_) {
        if (f.after_tick == m.u.sample.tick && !run_over_) {
          armed_.push_back({from_fw_.size() + static_cast<std::size_t>(f.offset), f});
        }
      }
      std::stable_sort(armed_.begin(), armed_.end(),
                       [](const Armed& x, const Armed& y) { return x.at < y.at; });
    }
    if (!frame_.empty() && bp_decode(frame_.data(), frame_.size(), &m) == 1 &&
        m.type == BP_FINISHED) {
      run_over_ = true;  // no faults after the end of the run
    }
    frame_.clear();
  }

  std::size_t needed(const ScheduledFault& f) const {
    switch (f.kind) {
      case LineFault::kDropBytes:
      case LineFault::kFlipBits:
        return BP_SAMPLE_WIRE_BYTES;
      case LineFault::kDuplicate:
        return static_cast<std::size_t>(f.count);
      case LineFault::kReorder:
        return static_cast<std::size_t>(f.count + f.count2);
      default:
        return 0;
    }
  }

  // Distinct positions in [0, n), `k` of them, in increasing order.
  std::vector<int> positions(int n, int k) {
    std::vector<int> all(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) all[static_cast<std::size_t>(i)] = i;
    std::shuffle(all.begin(), all.end(), rng_);
    all.resize(static_cast<std::size_t>(std::min(n, k)));
    std::sort(all.begin(), all.end());
    return all;
  }

  void apply(const ScheduledFault& f, std::vector<std::uint8_t> chunk) {
    ++applied_;
    switch (f.kind) {
      case LineFault::kDropBytes: {
        const std::vector<int> drop = positions(static_cast<int>(chunk.size()), f.count);
        for (auto it = drop.rbegin(); it != drop.rend(); ++it) chunk.erase(chunk.begin() + *it);
        break;
      }
      case LineFault::kFlipBits: {
        const std::vector<int> flip = positions(static_cast<int>(chunk.size()) * 8, f.count);
        for (int bit : flip) {
          chunk[static_cast<std::size_t>(bit / 8)] ^= static_cast<std::uint8_t>(1u << (bit % 8));
        }
        break;
      }
      case LineFault::kDuplicate: {
        const std::vector<std::uint8_t> copy = chunk;
        chunk.insert(chunk.end(), copy.begin(), copy.end());
        break;
      }
      case LineFault::kReorder:
        std::rotate(chunk.begin(), chunk.begin() + f.count, chunk.end());
        break;
      case LineFault::kGarbage:
        for (int i = 0; i < f.count; ++i) {
          chunk.push_back(static_cast<std::uint8_t>(rng_() & 0xff));
        }
        break;
      case LineFault::kStall:
        // What came before the stall point still goes out; what follows waits.
        hold_from_ = to_host_.size() + out_.size();
        hold_until_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double>(f.stall_s));
        break;
      case LineFault::kVanish:
        vanishing_ = true;
        vanish_since_ = Clock::now();
        break;
      case LineFault::kReset:
        if (on_reset_) on_reset_();
        break;
    }
    out_.insert(out_.end(), chunk.begin(), chunk.end());
  }

  // Moves the firmware's bytes to the host's queue, applying the faults.
  void process() {
    for (;;) {
      if (vanishing_) {
        pos_ += in_.size();
        in_.clear();
        return;
      }
      const std::size_t avail = pos_ + in_.size();
      std::size_t upto = avail;
      if (!armed_.empty()) upto = std::min(avail, std::max(pos_, armed_.front().at));
      out_.insert(out_.end(), in_.begin(), in_.begin() + static_cast<std::ptrdiff_t>(upto - pos_));
      in_.erase(in_.begin(), in_.begin() + static_cast<std::ptrdiff_t>(upto - pos_));
      pos_ = upto;
      if (armed_.empty() || armed_.front().at > pos_) return;
      const ScheduledFault f = armed_.front().fault;
      const std::size_t need = needed(f);
      if (in_.size() < need) return;  // wait for the rest of the chunk
      std::vector<std::uint8_t> chunk(in_.begin(), in_.begin() + static_cast<std::ptrdiff_t>(need));
      in_.erase(in_.begin(), in_.begin() + static_cast<std::ptrdiff_t>(need));
      pos_ += need;
      armed_.pop_front();
      apply(f, std::move(chunk));
    }
  }

  void write_to_host() {
    if (master_ < 0) return;
    const auto now = Clock::now();
    const std::size_t free_upto = now < hold_until_ ? hold_from_ : SIZE_MAX;
    while (!out_.empty() && to_host_.size() < free_upto) {
      const std::size_t len = std::min(out_.size(), free_upto - to_host_.size());
      // Stamped before the write: the host may read (and act on) the bytes
      // before this thread runs again.
      const auto when = Clock::now();
      const ssize_t n = ::write(master_, out_.data(), len);
      if (n <= 0) break;
      to_host_.insert(to_host_.end(), out_.begin(), out_.begin() + n);
      out_.erase(out_.begin(), out_.begin() + n);
      writes_.emplace_back(to_host_.size(), when);
    }
    if (vanishing_ && out_.empty()) {
      // Gone once the host has read everything sent before (or 2 s passed).
      int unread = 0;
      ::ioctl(slave_, FIONREAD, &unread);
      if (unread == 0) {
        ++drained_polls_;
      } else {
        drained_polls_ = 0;
      }
      if (drained_polls_ >= 10 || now - vanish_since_ > std::chrono::seconds(2)) {
        close_host_port();
        vanished_ = true;
      }
    }
  }

  struct Armed {
    std::size_t at;  // offset in the firmware's stream
    ScheduledFault fault;
  };

  std::string link_;
  std::vector<ScheduledFault> faults_;
  std::mt19937 rng_;
  std::function<void()> on_reset_;
  std::string error_;
  int fw_ = -1, master_ = -1, slave_ = -1;
  std::thread thread_;
  std::atomic<bool> stop_{false};

  std::vector<std::uint8_t> from_fw_, to_host_;
  std::vector<std::pair<std::size_t, Clock::time_point>> writes_;
  std::vector<std::uint8_t> frame_;
  std::deque<Armed> armed_;
  std::deque<std::uint8_t> in_;
  std::size_t pos_ = 0;  // offset in the firmware's stream of in_.front()
  std::vector<std::uint8_t> out_, to_fw_;
  Clock::time_point hold_until_{};
  std::size_t hold_from_ = 0;  // offset in the host's stream where a stall begins
  bool run_over_ = false;
  bool vanishing_ = false;
  std::atomic<bool> vanished_{false};
  Clock::time_point vanish_since_{};
  int drained_polls_ = 0;
  int applied_ = 0;
};

}  // namespace boram::testing
