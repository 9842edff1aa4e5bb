#include "io/serial_port.hpp"

#include <fmt/format.h>
#include <libserialport.h>
#include <poll.h>

#include <cerrno>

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
    throw Error(fmt::format("{}: cannot open the serial port: {}", path, last_error()));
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
  if (port_ != nullptr) {
    sp_close(port_);
    sp_free_port(port_);
  }
}

bool SerialPort::write(const std::uint8_t* data, std::size_t n) {
  if (port_ == nullptr) return false;
  const sp_return r = sp_blocking_write(port_, data, n, 1000);
  return r >= 0 && static_cast<std::size_t>(r) == n;
}

long SerialPort::read(std::uint8_t* buf, std::size_t cap, unsigned timeout_ms) {
  if (port_ == nullptr) return -1;
  int fd = -1;
  if (sp_get_port_handle(port_, &fd) != SP_OK) return -1;
  // poll() tells a vanished device (POLLHUP/POLLERR) from a quiet one.
  pollfd p{fd, POLLIN, 0};
  const int ready = ::poll(&p, 1, static_cast<int>(timeout_ms));
  if (ready < 0) return errno == EINTR ? 0 : -1;
  if (ready == 0) return 0;
  if ((p.revents & POLLIN) == 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0) return -1;
  const sp_return r = sp_nonblocking_read(port_, buf, cap);
  if (r < 0) return -1;
  if (r == 0 && (p.revents & (POLLHUP | POLLERR)) != 0) return -1;
  return static_cast<long>(r);
}

}  // namespace boram
