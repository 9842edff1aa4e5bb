#include "link/serial_port.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <vector>

#include "core/error.hpp"
#include "link/line_settings.hpp"

namespace boram {

namespace {

// "pid 1234 (boram capture --port ...)": the process's command line, or its
// name, or just its id.
std::string describe_process(long pid) {
  std::ifstream in(fmt::format("/proc/{}/cmdline", pid), std::ios::binary);
  std::string cmdline((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!cmdline.empty() && cmdline.back() == '\0') cmdline.pop_back();
  for (char& c : cmdline) {
    if (c == '\0') c = ' ';
  }
  if (cmdline.size() > 120) cmdline = cmdline.substr(0, 117) + "...";
  if (cmdline.empty()) return fmt::format("pid {}", pid);
  return fmt::format("pid {} ({})", pid, cmdline);
}

bool alive(long pid) {
  return pid > 0 && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM);
}

// The process holding a flock() on the file `st` describes, from /proc/locks
// ("1: FLOCK  ADVISORY  WRITE 1234 00:17:5 0 EOF"); nullopt when none is
// listed (or /proc is not there).
std::optional<long> flock_holder(const struct stat& st) {
  std::ifstream in("/proc/locks");
  const std::string id = fmt::format("{:02x}:{:02x}:{}", major(st.st_dev), minor(st.st_dev),
                                     static_cast<unsigned long>(st.st_ino));
  for (std::string line; std::getline(in, line);) {
    std::istringstream words(line);
    std::string n, kind, mode, access, dev;
    long pid = 0;
    if (!(words >> n >> kind)) continue;
    if (kind == "->") continue;  // a waiter
    if (!(words >> mode >> access >> pid >> dev)) continue;
    if (kind == "FLOCK" && dev == id && pid != ::getpid()) return pid;
  }
  return std::nullopt;
}

// The processes (other than this one) that have `device` open, by their
// /proc/PID/fd links; those this user may look at.
std::vector<long> processes_with_open(const std::string& device) {
  std::vector<long> out;
  DIR* proc = ::opendir("/proc");
  if (proc == nullptr) return out;
  while (const dirent* e = ::readdir(proc)) {
    char* end = nullptr;
    const long pid = std::strtol(e->d_name, &end, 10);
    if (end == e->d_name || *end != '\0' || pid == ::getpid()) continue;
    const std::string fd_dir = fmt::format("/proc/{}/fd", pid);
    DIR* fds = ::opendir(fd_dir.c_str());
    if (fds == nullptr) continue;
    while (const dirent* f = ::readdir(fds)) {
      char target[PATH_MAX];
      const std::string link = fd_dir + "/" + f->d_name;
      const ssize_t n = ::readlink(link.c_str(), target, sizeof target - 1);
      if (n <= 0) continue;
      if (std::string(target, static_cast<std::size_t>(n)) == device) {
        out.push_back(pid);
        break;
      }
    }
    ::closedir(fds);
  }
  ::closedir(proc);
  return out;
}

// The UUCP lock file of Debian's serial tools (minicom, cu, ...) for the
// device: /var/lock/LCK..ttyUSB0, holding the owner's pid; its pid when
// that process still runs.
std::optional<long> uucp_lock_holder(const std::string& device) {
  std::string name = device.rfind("/dev/", 0) == 0 ? device.substr(5) : device;
  if (name.find('/') != std::string::npos) name = name.substr(name.rfind('/') + 1);
  std::ifstream in("/var/lock/LCK.." + name, std::ios::binary);
  if (!in) return std::nullopt;
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  long pid = 0;
  if (text.size() == sizeof(int)) {
    int binary = 0;  // the old binary form
    std::memcpy(&binary, text.data(), sizeof binary);
    pid = binary;
  } else {
    pid = std::strtol(text.c_str(), nullptr, 10);
  }
  if (pid == ::getpid() || !alive(pid)) return std::nullopt;
  return pid;
}

std::string in_use(const std::string& path, const std::string& who) {
  return fmt::format(
      "{}: the port is in use by another program{}; close it (or wait for it to end) and try "
      "again",
      path, who.empty() ? std::string() : ": " + who);
}

}  // namespace

SerialPort::SerialPort(const std::string& path, int baud) : path_(path) {
  char resolved[PATH_MAX];
  const std::string device = ::realpath(path.c_str(), resolved) != nullptr ? resolved : path;
  if (const std::optional<long> pid = uucp_lock_holder(device)) {
    throw Error(in_use(path, describe_process(*pid) + ", by its lock file /var/lock/LCK.." +
                                 device.substr(device.rfind('/') + 1)),
                ErrorKind::kDevice);
  }
  fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0 && errno == EBUSY) {
    // Another program opened it exclusively (TIOCEXCL).
    std::string who;
    for (const long pid : processes_with_open(device)) {
      who += (who.empty() ? "" : ", ") + describe_process(pid);
    }
    throw Error(in_use(path, who), ErrorKind::kDevice);
  }
  if (fd_ < 0) {
    throw Error(fmt::format("{}: cannot open the serial port: {}", path, std::strerror(errno)),
                ErrorKind::kDevice);
  }
  auto fail = [this](const std::string& why) {
    ::close(fd_);
    fd_ = -1;
    return Error(fmt::format("{}: {}", path_, why), ErrorKind::kDevice);
  };
  if (!::isatty(fd_)) throw fail("not a serial port (not a terminal device)");
  // The port is this process's alone: an advisory lock that every boram
  // takes (root included) and TIOCEXCL, which makes the kernel refuse other
  // programs' opens (but root's). Both end when the port is closed.
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    if (err != EWOULDBLOCK) {
      throw fail(fmt::format("cannot lock the port: {}", std::strerror(err)));
    }
    struct stat st {};
    std::string who;
    if (::fstat(fd_, &st) == 0) {
      if (const std::optional<long> pid = flock_holder(st)) who = describe_process(*pid);
    }
    ::close(fd_);
    fd_ = -1;
    throw Error(in_use(path, who), ErrorKind::kDevice);
  }
  ::ioctl(fd_, TIOCEXCL);
  if (const int err = line::set_raw_8n1(fd_, baud); err != 0) {
    throw fail(fmt::format("cannot set raw 8N1 at {} baud: {}", baud, std::strerror(err)));
  }
  // A USB serial adapter rounds the rate to what its clock divides down
  // to; one that lands more than 2 % off (a UART's tolerance) garbles every
  // frame, so say so now rather than with a stream of bad CRCs.
  const int actual = line::baud_of(fd_);
  if (actual < 0)
    throw fail(fmt::format("cannot read the line's settings: {}", std::strerror(errno)));
  if (std::abs(actual - baud) > 0.02 * baud) {
    throw fail(
        fmt::format("the port runs at {} baud, not the {} asked for (its adapter cannot "
                    "make that rate; the firmware's is set at build time, BORAM_BAUD)",
                    actual, baud));
  }
  ::tcflush(fd_, TCIOFLUSH);
}

SerialPort::~SerialPort() {
  if (fd_ < 0) return;
  // A pty's other side (boram-simrig) keeps the device open, so the kernel
  // would keep it exclusive after this close: give it back.
  ::ioctl(fd_, TIOCNXCL);
  ::close(fd_);
}

int SerialPort::baud() const { return line::baud_of(fd_); }

bool SerialPort::write(const std::uint8_t* data, std::size_t n) {
  std::size_t done = 0;
  while (done < n) {
    const ssize_t w = ::write(fd_, data + done, n - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN) {
        pollfd p{fd_, POLLOUT, 0};
        if (::poll(&p, 1, 1000) <= 0) return false;
        continue;
      }
      return false;
    }
    done += static_cast<std::size_t>(w);
  }
  return true;
}

long SerialPort::read(std::uint8_t* buf, std::size_t cap, unsigned timeout_ms) {
  // poll() tells a vanished device (POLLHUP/POLLERR) from a quiet one.
  pollfd p{fd_, POLLIN, 0};
  const int ready = ::poll(&p, 1, static_cast<int>(timeout_ms));
  if (ready < 0) return errno == EINTR ? 0 : -1;
  if (ready == 0) return 0;
  if ((p.revents & POLLIN) == 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0) return -1;
  const ssize_t r = ::read(fd_, buf, cap);
  if (r < 0) return errno == EAGAIN || errno == EINTR ? 0 : -1;
  if (r == 0) return -1;
  return static_cast<long>(r);
}

}  // namespace boram
