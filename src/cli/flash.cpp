// boram flash: a firmware (ELF or HEX) written to an Arduino through its boot
// loader with avrdude, after checking it is built for the board's MCU and
// fits below the boot loader (link/flash.hpp, docs/firmware.md "Flashing").
#include "link/flash.hpp"

#include <fmt/format.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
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

// A signal that reaches boram while avrdude writes is forwarded to avrdude
// (a kill of boram's pid alone would otherwise leave it writing), and boram
// waits for it to end; avrdude gets SIGKILL if it has not ended 5 s later.
std::atomic<pid_t> g_avrdude{0};
std::atomic<int> g_signal{0};
extern "C" void forward_signal(int sig) {
  g_signal = sig;
  if (const pid_t pid = g_avrdude; pid > 0) {
    ::kill(pid, sig);
    ::alarm(5);
  }
}
extern "C" void kill_avrdude(int) {
  if (const pid_t pid = g_avrdude; pid > 0) ::kill(pid, SIGKILL);
}

// avrdude run to its end, its output captured, with SIGINT, SIGTERM and
// SIGHUP forwarded to it; `interrupted` is the signal that came, or 0.
Child::Output run_avrdude(const std::string& avrdude, const std::vector<std::string>& args,
                          int& interrupted) {
  SpawnOptions spawn;
  spawn.in = ChildStream::kNull;
  spawn.out = ChildStream::kPipe;
  spawn.err = ChildStream::kPipe;
  Child child = Child::spawn(avrdude, args, spawn);
  g_signal = 0;
  g_avrdude = child.pid();
  struct sigaction forward {
  }, alarm_kill{}, old_int{}, old_term{}, old_hup{}, old_alarm{};
  forward.sa_handler = forward_signal;
  sigemptyset(&forward.sa_mask);
  alarm_kill.sa_handler = kill_avrdude;
  sigemptyset(&alarm_kill.sa_mask);
  sigaction(SIGINT, &forward, &old_int);
  sigaction(SIGTERM, &forward, &old_term);
  sigaction(SIGHUP, &forward, &old_hup);
  sigaction(SIGALRM, &alarm_kill, &old_alarm);
  Child::Output r = child.communicate();
  g_avrdude = 0;
  ::alarm(0);
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  sigaction(SIGHUP, &old_hup, nullptr);
  sigaction(SIGALRM, &old_alarm, nullptr);
  interrupted = g_signal;
  return r;
}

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
  int interrupted = 0;
  const Child::Output r = run_avrdude(*avrdude, args, interrupted);
  if (o.verbose) fmt::print(stderr, "{}{}", r.out, r.err);
  if (interrupted != 0) {
    throw Error(fmt::format(
        "{}: flashing interrupted ({}): avrdude was stopped and has ended; the board may hold a "
        "partial image of {} and not run it. Flashing again fixes it (the boot loader is not "
        "written): {}",
        o.port,
        interrupted == SIGINT    ? "SIGINT"
        : interrupted == SIGTERM ? "SIGTERM"
                                 : "SIGHUP",
        image.path, invocation()));
  }
  if (r.exit_code != 0)
    throw Error(avrdude_failure_message(r.out + r.err, board, o.port), ErrorKind::kDevice);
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
