// boram flash: a firmware (ELF or HEX) written to an Arduino through its boot
// loader with avrdude, after checking it is built for the board's MCU and
// fits below the boot loader (link/flash.hpp, docs/firmware.md "Flashing").
#include "link/flash.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "core/error.hpp"
#include "present/subprocess.hpp"

namespace boram::cli {
namespace flash_cmd {

struct FlashOptions {
  std::string port, board, firmware;
  int attempts = 0;  // 0: avrdude's own (10)
  bool dry_run = false, json = false, verbose = false;
};

// The command as a shell would take it back (for --dry-run).
std::string shell_line(const std::string& program, const std::vector<std::string>& args) {
  auto quote = [](const std::string& a) {
    if (!a.empty() && a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                          "0123456789-_./:=+,@") == std::string::npos) {
      return a;
    }
    std::string q = "'";
    for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  };
  std::string line = quote(program);
  for (const std::string& a : args) line += " " + quote(a);
  return line;
}

int run(const FlashOptions& o) {
  const ArduinoBoard& board = flash_board(o.board);
  const FlashImage image = check_flash_image(o.firmware, board);
  for (const std::string& w : image.warnings) fmt::print(stderr, "warning: {}\n", w);
  const std::vector<std::string> args = avrdude_args(board, o.port, image, o.attempts);
  const std::optional<std::string> avrdude = find_on_path("avrdude");
  auto result = [&](bool written) {
    return nlohmann::json{{"board", board.name},
                          {"mcu", board.mcu},
                          {"port", o.port},
                          {"firmware", image.path},
                          {"format", image.elf ? "elf" : "hex"},
                          {"bytes", image.total_bytes},
                          {"app_flash_bytes", board.boot_start_bytes},
                          {"baud", board.baud},
                          {"avrdude", shell_line(avrdude.value_or("avrdude"), args)},
                          {"written", written}};
  };
  if (o.dry_run) {
    if (o.json) {
      print_json(result(false));
    } else {
      fmt::print("{}\n", shell_line(avrdude.value_or("avrdude"), args));
    }
    return 0;
  }
  if (!avrdude) {
    throw Error("avrdude is not installed (not on PATH): apt-get install avrdude");
  }
  fmt::print(stderr, "flash: {} bytes of {} to the {} on {} ({} baud), through avrdude\n",
             image.total_bytes, image.path, board.description, o.port, board.baud);
  const Child::Output r = run_captured(*avrdude, args, ChildStream::kNull);
  if (o.verbose) fmt::print(stderr, "{}{}", r.out, r.err);
  if (r.exit_code != 0) throw Error(avrdude_failure_message(r.out + r.err, board, o.port));
  if (o.json) {
    print_json(result(true));
  } else {
    fmt::print("wrote and verified {} bytes of {} on the {} at {}\n", image.total_bytes, image.path,
               board.description, o.port);
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<FlashOptions>();
  CLI::App* sub = root.add_subcommand(
      "flash",
      "Write a firmware (the .elf, or a .hex) to an Arduino through its boot loader with "
      "avrdude, after checking it fits below the boot loader and, for an ELF, that it is built "
      "for the board's MCU (a HEX does not say its MCU: only its size is checked)");
  sub->add_option("--port", opts->port, "the board's serial port (boram ports lists them)")
      ->required();
  std::string boards;  // formats/boards.hpp's table: each name, what it is, its rate
  for (const ArduinoBoard& b : arduino_boards()) {
    boards += fmt::format("{}{} ({}, {} baud)", boards.empty() ? "" : " | ", b.name, b.description,
                          b.baud);
  }
  sub->add_option("--board", opts->board, boards)
      ->required()
      ->check(CLI::IsMember(arduino_board_names()));
  sub->add_option("FIRMWARE", opts->firmware, "firmware_logger.elf, firmware_balance.elf or .hex")
      ->required();
  sub->add_option("--attempts", opts->attempts,
                  "times avrdude tries to get in sync with the boot loader (default avrdude's "
                  "10, about 6 s each when the board does not answer)")
      ->check(CLI::Range(1, 100));
  sub->add_flag("--dry-run", opts->dry_run,
                "check the firmware against the board and print the avrdude command, without "
                "running it");
  sub->add_flag("--verbose", opts->verbose, "show avrdude's own output on stderr");
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(12, setup);

}  // namespace flash_cmd
}  // namespace boram::cli
