// The serial ports this machine has (libserialport's enumeration: the USB
// descriptors of each adapter), and which of them look like an Arduino, for
// `boram ports`.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace boram {

struct PortInfo {
  std::string path;         // /dev/ttyACM0, /dev/ttyUSB0, ...
  std::string description;  // libserialport's one-line description
  bool usb = false;
  int vid = -1, pid = -1;  // USB vendor and product ids; -1 when not USB
  std::string manufacturer, product, serial_number;
};

// Every serial port the system lists, in libserialport's order. Throws
// boram::Error when the enumeration itself fails.
std::vector<PortInfo> list_ports();

// What a USB vendor:product pair says about the board: the Arduino boards'
// own ids (Uno, Mega, Leonardo, ...), and the USB serial chips Arduino boards
// and their clones carry (FTDI FT232R on the Diecimila, Duemilanove and the
// old Nano; CH340 and CP210x on most clones). nullopt: nothing Arduino-like.
std::optional<std::string> arduino_guess(int vid, int pid);

// The port to use: the only one that looks like an Arduino; nullopt when
// none does or more than one does.
std::optional<std::string> port_to_use(const std::vector<PortInfo>& ports);

}  // namespace boram
