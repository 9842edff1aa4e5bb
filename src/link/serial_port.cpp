#include "link/serial_port.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "core/error.hpp"
#include "link/line_settings.hpp"

namespace boram {

SerialPort::SerialPort(const std::string& path, int baud) : path_(path) {
  fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    throw Error(fmt::format("{}: cannot open the serial port: {}", path, std::strerror(errno)));
  }
  auto fail = [this](const std::string& why) {
    ::close(fd_);
    fd_ = -1;
    return Error(fmt::format("{}: {}", path_, why));
  };
  if (!::isatty(fd_)) throw fail("not a serial port (not a terminal device)");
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
  if (fd_ >= 0) ::close(fd_);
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
