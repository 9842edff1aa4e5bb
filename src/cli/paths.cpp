#include "cli/paths.hpp"

#include <map>
#include <set>
#include <stdexcept>

#include "formats/toml_fields.hpp"

namespace boram::cli {
namespace {

// Each marked option: its input role, or the files written from it.
struct Role {
  bool input = false;
  std::vector<WrittenFile> written;
};

std::map<const CLI::Option*, Role>& roles() {
  static std::map<const CLI::Option*, Role> r;
  return r;
}

// The subcommands that run through set_run.
std::set<const CLI::App*>& checked_subcommands() {
  static std::set<const CLI::App*> s;
  return s;
}

std::string flag_name(const CLI::Option* option) {
  std::string name = option->get_name();
  return name.empty() ? option->get_name(true) : name;
}

void check(const CLI::App* sub, const CLI::Option* force) {
  std::vector<InputPath> inputs;
  std::vector<OutputTarget> outputs;
  for (const CLI::Option* option : sub->get_options()) {
    auto it = roles().find(option);
    if (it == roles().end()) continue;
    for (const std::string& value : option->results()) {
      if (it->second.input) inputs.push_back({flag_name(option), value});
      if (value.empty()) continue;
      for (const WrittenFile& f : it->second.written) {
        outputs.push_back({flag_name(option), f.path ? f.path(value) : value, &f.kind});
      }
    }
  }
  check_output_paths(inputs, outputs, force != nullptr && force->count() > 0);
}

}  // namespace

CLI::Option* reads_files(CLI::Option* option) {
  roles()[option].input = true;
  return option;
}

CLI::Option* writes_files(CLI::Option* option, std::vector<WrittenFile> files) {
  auto& written = roles()[option].written;
  for (WrittenFile& f : files) written.push_back(std::move(f));
  return option;
}

CLI::Option* writes_file(CLI::Option* option, OutputKind kind) {
  return writes_files(option, {WrittenFile{{}, std::move(kind)}});
}

void set_run(CLI::App* sub, int& exit_code, std::function<int()> run) {
  checked_subcommands().insert(sub);
  bool writes = false;
  for (const CLI::Option* option : sub->get_options()) {
    auto it = roles().find(option);
    writes = writes || (it != roles().end() && !it->second.written.empty());
  }
  bool reads = false;
  for (const CLI::Option* option : sub->get_options()) {
    auto it = roles().find(option);
    reads = reads || (it != roles().end() && it->second.input);
  }
  CLI::Option* allow_unknown = nullptr;
  if (reads) {
    allow_unknown = sub->add_flag(
        "--allow-unknown-keys",
        "Warn about a key that parameter, experiment or scenario files do not define, instead "
        "of refusing the file (a misspelt key leaves its value unset)");
  }
  CLI::Option* force = nullptr;
  if (writes) {
    force = sub->add_flag("--force",
                          "Replace an existing output file even when it is not this command's "
                          "own kind of output (an input is never overwritten)");
  }
  sub->callback([sub, force, allow_unknown, &exit_code, run = std::move(run)] {
    check(sub, force);
    set_unknown_keys_allowed(allow_unknown != nullptr && allow_unknown->count() > 0);
    exit_code = run();
  });
}

void verify_path_checks(const CLI::App& root) {
  for (const CLI::App* sub : root.get_subcommands({})) {
    bool marked = false;
    for (const CLI::Option* option : sub->get_options()) marked = marked || roles().count(option);
    if (marked && checked_subcommands().count(sub) == 0) {
      throw std::logic_error("boram " + sub->get_name() +
                             " declares its files but does not run through set_run");
    }
    verify_path_checks(*sub);
  }
}

}  // namespace boram::cli
