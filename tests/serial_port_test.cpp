// link/serial_port on a pseudo-terminal: the termios2 path a USB serial
// adapter takes (link/line_settings.hpp), with the firmwares' non-standard
// rates read back from the driver, raw bytes both ways, and the refusals.
#include "link/serial_port.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/ioctl.h>
#include <sys/wait.h>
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

std::string refusal_of(const std::string& path) {
  try {
    SerialPort port(path, 250000);
  } catch (const Error& e) {
    return e.what();
  }
  return "(opened)";
}

// A port already in use (issue 30, item 6) is refused when it is opened,
// saying so and naming the process that holds it, rather than failing the
// handshake later: boram takes its ports exclusively (a flock() every boram
// honours, root included, and TIOCEXCL for other programs), gives them back
// when it closes them, and honours the lock files of Debian's serial tools.
TEST(SerialPort, APortInUseIsRefusedNamingItsHolder) {
  Pty pty;
  const std::string in_use = pty.slave() +
                             ": the port is in use by another program; close it (or wait for it "
                             "to end) and try again";
  {
    SerialPort first(pty.slave(), 250000);
    EXPECT_EQ(refusal_of(pty.slave()), in_use);
    // Exclusive for other programs too.
    const int other = ::open(pty.slave().c_str(), O_RDWR | O_NOCTTY);
    ASSERT_GE(other, 0);
    int exclusive = 0;
    ASSERT_EQ(::ioctl(other, TIOCGEXCL, &exclusive), 0);
    EXPECT_EQ(exclusive, 1);
    ::close(other);
  }
  // Given back on close: opened again, and no longer exclusive.
  EXPECT_EQ(refusal_of(pty.slave()), "(opened)");
  {
    const int other = ::open(pty.slave().c_str(), O_RDWR | O_NOCTTY);
    int exclusive = 1;
    ASSERT_EQ(::ioctl(other, TIOCGEXCL, &exclusive), 0);
    EXPECT_EQ(exclusive, 0);
    ::close(other);
  }
  // Held by another process: named by its pid and command line.
  int ready[2];
  int release[2];
  ASSERT_EQ(::pipe(ready), 0);
  ASSERT_EQ(::pipe(release), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(ready[0]);
    ::close(release[1]);
    try {
      SerialPort held(pty.slave(), 250000);
      char c = 'r';
      if (::write(ready[1], &c, 1) != 1) ::_exit(2);
      if (::read(release[0], &c, 1) < 0) ::_exit(3);  // until the parent closes the pipe
    } catch (...) {
      ::_exit(1);
    }
    ::_exit(0);
  }
  ::close(ready[1]);
  ::close(release[0]);
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  EXPECT_EQ(refusal_of(pty.slave())
                .rfind(pty.slave() + ": the port is in use by another program: pid " +
                           std::to_string(child) + " (",
                       0),
            0u)
      << refusal_of(pty.slave());
  ::close(release[1]);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  ::close(ready[0]);
  // A lock file of minicom's kind, /var/lock/LCK..NAME, of a live process.
  const std::string name = pty.slave().substr(pty.slave().rfind('/') + 1);
  const std::string lock = "/var/lock/LCK.." + name;
  if (::access("/var/lock", W_OK) == 0 && ::access(lock.c_str(), F_OK) != 0) {
    write_text(lock, fmt::format("{:>10}\n", ::getppid()));
    EXPECT_EQ(refusal_of(pty.slave())
                  .rfind(pty.slave() + ": the port is in use by another program: pid " +
                             std::to_string(::getppid()),
                         0),
              0u)
        << refusal_of(pty.slave());
    EXPECT_NE(refusal_of(pty.slave()).find("by its lock file " + lock), std::string::npos);
    // A stale one (its process gone) is not a holder.
    write_text(lock, fmt::format("{:>10}\n", child));
    EXPECT_EQ(refusal_of(pty.slave()), "(opened)");
    ::unlink(lock.c_str());
  }
}

}  // namespace serial_port_test
}  // namespace boram::testing
