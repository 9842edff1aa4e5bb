// A serial port, or anything else bytes go through, for `boram capture` and
// `boram gains --upload`. Raw 8N1, no flow control.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace boram {

// Where capture's bytes go and come from.
class ByteLink {
 public:
  virtual ~ByteLink() = default;
  // Writes all of `n` bytes; returns false when the link is gone.
  virtual bool write(const std::uint8_t* data, std::size_t n) = 0;
  // Reads up to `cap` bytes, waiting at most `timeout_ms` for the first.
  // Returns the count (0 on timeout) or -1 when the link is gone.
  virtual long read(std::uint8_t* buf, std::size_t cap, unsigned timeout_ms) = 0;
  virtual std::string name() const = 0;
};

class SerialPort : public ByteLink {
 public:
  // Opens `path` at `baud`, raw 8N1, through termios2
  // (link/line_settings.hpp): one path for a USB serial adapter and for
  // boram-simrig's pseudo-terminal, so the tests run the code a board's
  // user runs. Throws boram::Error naming the port and the reason, also
  // when the driver cannot make the rate within 2 %.
  SerialPort(const std::string& path, int baud);
  ~SerialPort() override;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  bool write(const std::uint8_t* data, std::size_t n) override;
  long read(std::uint8_t* buf, std::size_t cap, unsigned timeout_ms) override;
  std::string name() const override { return path_; }
  // The baud rate the driver holds (termios2's c_ospeed).
  int baud() const;

 private:
  int fd_ = -1;
  std::string path_;
};

}  // namespace boram
