// link/port_list: which USB ids look like an Arduino and which port to use
// (the ids from Arduino's boards.txt and the chips' vendors), and
// `boram ports` on this machine, whatever ports it has.
#include "link/port_list.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cli_runner.hpp"

namespace boram::testing {
namespace port_list_test {

TEST(PortList, KnowsTheBoardsAndTheirUsbSerialChips) {
  EXPECT_EQ(arduino_guess(0x2341, 0x0043).value_or(""), "Arduino Uno R3");
  EXPECT_EQ(arduino_guess(0x2341, 0x1234).value_or(""), "an Arduino board");
  EXPECT_NE(arduino_guess(0x0403, 0x6001).value_or("").find("Diecimila"), std::string::npos);
  EXPECT_NE(arduino_guess(0x1a86, 0x7523).value_or("").find("CH340"), std::string::npos);
  EXPECT_FALSE(arduino_guess(0x0403, 0x6010));  // an FTDI FT2232, not on Arduino boards
  EXPECT_FALSE(arduino_guess(0x046d, 0xc52b));  // a mouse receiver
  EXPECT_FALSE(arduino_guess(-1, -1));          // not USB
}

TEST(PortList, UsesTheOnlyArduinoLikePort) {
  PortInfo uno{"/dev/ttyACM0", "Arduino Uno", true, 0x2341, 0x0043, "Arduino", "Uno", "7563"};
  PortInfo clone{"/dev/ttyUSB0", "USB2.0-Serial", true, 0x1a86, 0x7523, "", "", ""};
  PortInfo builtin{"/dev/ttyS0", "16550A UART", false, -1, -1, "", "", ""};
  EXPECT_EQ(port_to_use({builtin, uno}).value_or(""), "/dev/ttyACM0");
  EXPECT_FALSE(port_to_use({uno, clone}));  // two: the user must say
  EXPECT_FALSE(port_to_use({builtin}));
  EXPECT_FALSE(port_to_use({}));
}

TEST(PortsCli, ListsThisMachinesPorts) {
  RunResult text = run_boram({"ports"});
  EXPECT_EQ(text.exit_code, 0) << text.err;
  RunResult json = run_boram({"ports", "--json"});
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const nlohmann::json j = nlohmann::json::parse(json.out);
  ASSERT_TRUE(j["ports"].is_array());
  for (const auto& p : j["ports"]) {
    EXPECT_EQ(p["path"].get<std::string>().rfind("/dev/", 0), 0u) << p.dump();
    // What the system does not say is null, never "" (issue 30, item 14).
    for (const char* key : {"description", "manufacturer", "product", "serial_number"}) {
      ASSERT_TRUE(p.contains(key)) << key;
      EXPECT_TRUE(p[key].is_null() || (p[key].is_string() && !p[key].get<std::string>().empty()))
          << key << ": " << p.dump();
    }
    EXPECT_NE(text.out.find(p["path"].get<std::string>()), std::string::npos) << text.out;
  }
  if (j["ports"].empty()) {
    EXPECT_NE(text.out.find("no serial ports"), std::string::npos) << text.out;
  }
}

}  // namespace port_list_test
}  // namespace boram::testing
