#include "link/serial_port.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <libserialport.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "core/error.hpp"

namespace boram {
namespace {

std::string last_error() {
  char* msg = sp_last_error_message();
  std::string s = msg != nullptr ? msg : "unknown error";
  sp_free_error_message(msg);
  return s;
}

}  // namespace

SerialPort::SerialPort(const std::string& path, int baud) : path_(path) {
  if (sp_get_port_by_name(path.c_str(), &port_) != SP_OK) {
    port_ = nullptr;
    fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) {
      throw Error(fmt::format("{}: cannot open the serial port: {}", path, std::strerror(errno)));
    }
    if (!::isatty(fd_)) {
      ::close(fd_);
      fd_ = -1;
      throw Error(fmt::format("{}: not a serial port (not a terminal device)", path));
    }
    termios t{};
    ::tcgetattr(fd_, &t);
    ::cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    ::tcsetattr(fd_, TCSANOW, &t);
    ::tcflush(fd_, TCIOFLUSH);
    return;
  }
  if (sp_open(port_, SP_MODE_READ_WRITE) != SP_OK) {
    std::string why = last_error();
    sp_free_port(port_);
    port_ = nullptr;
    throw Error(fmt::format("{}: cannot open the serial port: {}", path, why));
  }
  // A pseudo-terminal (boram-simrig) takes any setting or refuses odd bauds;
  // neither matters there, so only the real port's failures are errors.
  const bool set = sp_set_baudrate(port_, baud) == SP_OK;
  sp_set_bits(port_, 8);
  sp_set_parity(port_, SP_PARITY_NONE);
  sp_set_stopbits(port_, 1);
  sp_set_flowcontrol(port_, SP_FLOWCONTROL_NONE);
  if (!set && path.find("/pts/") == std::string::npos) {
    // Keep going on a pty-like device; a real port that refuses the baud is an error.
    enum sp_transport t = sp_get_port_transport(port_);
    if (t == SP_TRANSPORT_USB) {
      std::string why = last_error();
      sp_close(port_);
      sp_free_port(port_);
      port_ = nullptr;
      throw Error(fmt::format("{}: cannot set {} baud: {}", path, baud, why));
    }
  }
  sp_flush(port_, SP_BUF_BOTH);
}

SerialPort::~SerialPort() {
  if (fd_ >= 0) ::close(fd_);
  if (port_ != nullptr) {
    sp_close(port_);
    sp_free_port(port_);
  }
}

bool SerialPort::write(const std::uint8_t* data, std::size_t n) {
  if (fd_ >= 0) {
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
  if (port_ == nullptr) return false;
  const sp_return r = sp_blocking_write(port_, data, n, 1000);
  return r >= 0 && static_cast<std::size_t>(r) == n;
}

long SerialPort::read(std::uint8_t* buf, std::size_t cap, unsigned timeout_ms) {
  int fd = fd_;
  if (fd < 0) {
    if (port_ == nullptr || sp_get_port_handle(port_, &fd) != SP_OK) return -1;
  }
  // poll() tells a vanished device (POLLHUP/POLLERR) from a quiet one.
  pollfd p{fd, POLLIN, 0};
  const int ready = ::poll(&p, 1, static_cast<int>(timeout_ms));
  if (ready < 0) return errno == EINTR ? 0 : -1;
  if (ready == 0) return 0;
  if ((p.revents & POLLIN) == 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0) return -1;
  if (fd_ >= 0) {
    const ssize_t r = ::read(fd_, buf, cap);
    if (r < 0) return errno == EAGAIN || errno == EINTR ? 0 : -1;
    if (r == 0) return -1;
    return static_cast<long>(r);
  }
  const sp_return r = sp_nonblocking_read(port_, buf, cap);
  if (r < 0) return -1;
  if (r == 0 && (p.revents & (POLLHUP | POLLERR)) != 0) return -1;
  return static_cast<long>(r);
}

}  // namespace boram
