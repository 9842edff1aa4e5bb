// A serial port (libserialport), or anything else bytes go through, for
// `boram capture`. Raw 8N1, no flow control.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

struct sp_port;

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
  // Opens `path` at `baud`; throws boram::Error naming the port and the
  // reason. libserialport does not open pseudo-terminals (boram-simrig's
  // link): a tty it refuses is opened with termios directly, in raw mode.
  SerialPort(const std::string& path, int baud);
  ~SerialPort() override;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  bool write(const std::uint8_t* data, std::size_t n) override;
  long read(std::uint8_t* buf, std::size_t cap, unsigned timeout_ms) override;
  std::string name() const override { return path_; }

 private:
  ::sp_port* port_ = nullptr;  // libserialport, for real serial ports
  int fd_ = -1;                // plain POSIX, for what libserialport refuses (a pty)
  std::string path_;
};

}  // namespace boram
