// link/serial_port on a pseudo-terminal: the termios2 path a USB serial
// adapter takes (link/line_settings.hpp), with the firmwares' non-standard
// rates read back from the driver, raw bytes both ways, and the refusals.
#include "link/serial_port.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <cstring>
#include <string>

#include "cli_runner.hpp"
#include "core/error.hpp"
#include "link/line_settings.hpp"

namespace boram::testing {
namespace serial_port_test {

class Pty {
 public:
  Pty() {
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY);
    EXPECT_GE(master_, 0);
    EXPECT_EQ(::grantpt(master_), 0);
    EXPECT_EQ(::unlockpt(master_), 0);
    slave_ = ::ptsname(master_);
  }
  ~Pty() { ::close(master_); }
  int master() const { return master_; }
  const std::string& slave() const { return slave_; }

 private:
  int master_ = -1;
  std::string slave_;
};

TEST(SerialPort, SetsTheFirmwaresRatesAndReadsThemBack) {
  for (int baud : {115200, 250000, 1000000, 31337}) {
    Pty pty;
    SerialPort port(pty.slave(), baud);
    EXPECT_EQ(port.baud(), baud);
  }
}

TEST(SerialPort, IsRawEightBitsBothWays) {
  Pty pty;
  SerialPort port(pty.slave(), 250000);
  // Every byte value, CR, LF, XON/XOFF and ^C among them, arrives unchanged.
  std::uint8_t all[256];
  for (int i = 0; i < 256; ++i) all[i] = static_cast<std::uint8_t>(i);
  ASSERT_EQ(::write(pty.master(), all, sizeof all), 256);
  std::uint8_t got[256];
  std::size_t n = 0;
  while (n < sizeof got) {
    const long r = port.read(got + n, sizeof got - n, 1000);
    ASSERT_GT(r, 0);
    n += static_cast<std::size_t>(r);
  }
  EXPECT_EQ(std::memcmp(all, got, sizeof all), 0);
  ASSERT_TRUE(port.write(all, sizeof all));
  n = 0;
  while (n < sizeof got) {
    const ssize_t r = ::read(pty.master(), got + n, sizeof got - n);
    ASSERT_GT(r, 0);
    n += static_cast<std::size_t>(r);
  }
  EXPECT_EQ(std::memcmp(all, got, sizeof all), 0);
  EXPECT_EQ(port.read(got, sizeof got, 10), 0);  // quiet: a timeout, not an end
}

TEST(SerialPort, RefusesWhatIsNotASerialPort) {
  TempDir dir;
  const std::string file = dir.file("not-a-port");
  write_text(file, "x");
  for (const auto& [path, why] : {std::pair<std::string, std::string>{file, "not a serial port"},
                                  {dir.file("missing"), "cannot open the serial port"}}) {
    try {
      SerialPort port(path, 250000);
      ADD_FAILURE() << path;
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()).rfind(path + ": " + why, 0), 0u) << e.what();
    }
  }
}

}  // namespace serial_port_test
}  // namespace boram::testing
