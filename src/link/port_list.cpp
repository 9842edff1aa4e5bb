#include "link/port_list.hpp"

#include <fmt/format.h>
#include <libserialport.h>

#include <algorithm>
#include <array>

#include "core/error.hpp"

namespace boram {
namespace {

std::string or_empty(const char* s) { return s != nullptr ? s : ""; }

struct KnownId {
  int vid, pid;  // pid -1: any product of that vendor
  const char* what;
};

// USB ids from the vendors' own lists (Arduino's boards.txt, the chips' data
// sheets); the generic chips come last so that a board's own id wins.
constexpr std::array<KnownId, 14> kKnown{{
    {0x2341, 0x0001, "Arduino Uno"},
    {0x2341, 0x0043, "Arduino Uno R3"},
    {0x2341, 0x0243, "Arduino Uno R3"},
    {0x2341, 0x0010, "Arduino Mega 2560"},
    {0x2341, 0x0042, "Arduino Mega 2560 R3"},
    {0x2341, 0x0036, "Arduino Leonardo (boot loader)"},
    {0x2341, 0x8036, "Arduino Leonardo"},
    {0x2341, 0x0058, "Arduino Nano Every"},
    {0x2341, -1, "an Arduino board"},
    {0x2a03, 0x0043, "Arduino Uno R3 (arduino.org)"},
    {0x2a03, -1, "an Arduino board (arduino.org)"},
    {0x0403, 0x6001, "FTDI FT232R: the Diecimila, the Duemilanove or an old Nano"},
    {0x1a86, 0x7523, "CH340: most Uno and Nano clones"},
    {0x10c4, 0xea60, "CP210x: some Uno and Nano clones"},
}};

}  // namespace

std::vector<PortInfo> list_ports() {
  sp_port** ports = nullptr;
  if (sp_list_ports(&ports) != SP_OK) {
    char* msg = sp_last_error_message();
    const std::string why = or_empty(msg);
    sp_free_error_message(msg);
    throw Error(fmt::format("cannot list the serial ports: {}", why), ErrorKind::kDevice);
  }
  std::vector<PortInfo> out;
  for (sp_port** p = ports; *p != nullptr; ++p) {
    PortInfo info;
    info.path = or_empty(sp_get_port_name(*p));
    info.description = or_empty(sp_get_port_description(*p));
    info.usb = sp_get_port_transport(*p) == SP_TRANSPORT_USB;
    if (info.usb) {
      int vid = -1, pid = -1;
      if (sp_get_port_usb_vid_pid(*p, &vid, &pid) == SP_OK) {
        info.vid = vid;
        info.pid = pid;
      }
      info.manufacturer = or_empty(sp_get_port_usb_manufacturer(*p));
      info.product = or_empty(sp_get_port_usb_product(*p));
      info.serial_number = or_empty(sp_get_port_usb_serial(*p));
    }
    out.push_back(std::move(info));
  }
  sp_free_port_list(ports);
  return out;
}

std::optional<std::string> arduino_guess(int vid, int pid) {
  for (const KnownId& k : kKnown) {
    if (k.vid == vid && (k.pid == pid || k.pid == -1)) return std::string(k.what);
  }
  return std::nullopt;
}

std::optional<std::string> port_to_use(const std::vector<PortInfo>& ports) {
  std::optional<std::string> found;
  for (const PortInfo& p : ports) {
    if (!arduino_guess(p.vid, p.pid)) continue;
    if (found) return std::nullopt;
    found = p.path;
  }
  return found;
}

}  // namespace boram
