// boram ports: the serial ports this machine has, with their USB
// descriptions, which of them look like an Arduino, and which to give
// `boram capture --port` (docs/firmware.md).
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "link/port_list.hpp"

namespace boram::cli {
namespace ports_cmd {

struct PortsOptions {
  bool json = false;
};

std::string usb_id(const PortInfo& p) {
  return p.vid >= 0 ? fmt::format("{:04x}:{:04x}", p.vid, p.pid) : std::string("-");
}

// A text the system may not give: null in the JSON when it gave none.
nlohmann::json text_or_null(const std::string& s) {
  return s.empty() ? nlohmann::json() : nlohmann::json(s);
}

int run(const PortsOptions& o) {
  const std::vector<PortInfo> ports = list_ports();
  const std::optional<std::string> use = port_to_use(ports);
  if (o.json) {
    nlohmann::json list = nlohmann::json::array();
    for (const PortInfo& p : ports) {
      const auto guess = arduino_guess(p.vid, p.pid);
      list.push_back({{"path", p.path},
                      {"description", text_or_null(p.description)},
                      {"usb", p.usb},
                      {"usb_vid", p.vid >= 0 ? nlohmann::json(p.vid) : nlohmann::json()},
                      {"usb_pid", p.pid >= 0 ? nlohmann::json(p.pid) : nlohmann::json()},
                      {"manufacturer", text_or_null(p.manufacturer)},
                      {"product", text_or_null(p.product)},
                      {"serial_number", text_or_null(p.serial_number)},
                      {"arduino", guess ? nlohmann::json(*guess) : nlohmann::json()}});
    }
    print_json({{"ports", list}, {"use", use ? nlohmann::json(*use) : nlohmann::json()}});
    return 0;
  }
  if (ports.empty()) {
    fmt::print(
        "no serial ports: plug the board in (with a USB cable that carries data, not a "
        "charging-only one) and run this again\n");
    return 0;
  }
  fmt::print("{:<22} {:<10} {:<40} {}\n", "port", "usb id", "product (serial number)",
             "looks like");
  int arduinos = 0;
  for (const PortInfo& p : ports) {
    const auto guess = arduino_guess(p.vid, p.pid);
    arduinos += guess ? 1 : 0;
    std::string product = p.usb ? (p.product.empty() ? p.description : p.product) : p.description;
    if (!p.serial_number.empty()) product += " (" + p.serial_number + ")";
    fmt::print("{:<22} {:<10} {:<40} {}\n", p.path, usb_id(p), product, guess ? *guess : "-");
  }
  if (use) {
    fmt::print("\nuse: --port {}\n", *use);
  } else if (arduinos == 0) {
    fmt::print(
        "\nnone looks like an Arduino: plug the board in, or give --port of the one you know "
        "it is (a board behind an unlisted USB serial chip works all the same)\n");
  } else {
    fmt::print(
        "\n{} look like an Arduino: unplug the others, or tell them apart by serial number, "
        "and give --port\n",
        arduinos);
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<PortsOptions>();
  CLI::App* sub = root.add_subcommand(
      "ports",
      "List the serial ports with their USB descriptions (vendor:product id, product, serial "
      "number), mark the ones that look like an Arduino, and say which to give --port");
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(5, setup);

}  // namespace ports_cmd
}  // namespace boram::cli
