#include "io/identified_params.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <map>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/params.hpp"

namespace boram {
namespace {

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          out += fmt::format("\\u{:04x}", static_cast<int>(c));
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string number(double v) {
  std::string s = fmt::format("{}", v);  // shortest text that reads back the same
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

using Value = std::variant<double, std::string, bool, std::vector<double>>;

std::string text_of(const Value& v) {
  if (const double* d = std::get_if<double>(&v)) return number(*d);
  if (const std::string* s = std::get_if<std::string>(&v)) return quoted(*s);
  if (const bool* b = std::get_if<bool>(&v)) return *b ? "true" : "false";
  std::string out = "[";
  for (double d : std::get<std::vector<double>>(v)) {
    if (out.size() > 1) out += ", ";
    out += number(d);
  }
  return out + "]";
}

}  // namespace

std::string updated_params_text(const std::string& existing, const std::string& name,
                                const std::vector<ParamUpdate>& updates) {
  // table -> key -> value; "" is the top level.
  std::map<std::string, std::map<std::string, Value>> tables;
  if (!existing.empty()) {
    ParamSet old = ParamSet::parse(existing, name);
    for (const ParamEntry& e : old.entries()) {
      auto dot = e.key.rfind('.');
      std::string table = dot == std::string::npos ? "" : e.key.substr(0, dot);
      std::string key = dot == std::string::npos ? e.key : e.key.substr(dot + 1);
      tables[table][key] = e.value;
    }
  }
  for (const ParamUpdate& u : updates) {
    auto dot = u.key.rfind('.');
    std::string table = dot == std::string::npos ? "" : u.key.substr(0, dot);
    std::string key = dot == std::string::npos ? u.key : u.key.substr(dot + 1);
    if (const double* d = std::get_if<double>(&u.value)) {
      tables[table][key] = *d;
    } else {
      tables[table][key] = std::get<std::string>(u.value);
    }
  }
  tables[""]["format"] = std::string(kParamsFormat);
  std::string out =
      "# Identified values written by boram's fits; layer this file after the robot file,\n"
      "# e.g. `boram gains robot.toml THIS_FILE`. Each fit rewrites only its own keys.\n";
  out += fmt::format("format = {}\n", quoted(std::string(kParamsFormat)));
  for (const auto& [key, value] : tables[""]) {
    if (key != "format") out += fmt::format("{} = {}\n", key, text_of(value));
  }
  for (const auto& [table, keys] : tables) {
    if (table.empty()) continue;
    out += fmt::format("\n[{}]\n", table);
    for (const auto& [key, value] : keys) out += fmt::format("{} = {}\n", key, text_of(value));
  }
  ParamSet::parse(out, name);  // the result must read back
  return out;
}

void update_params_file(const std::string& path, const std::vector<ParamUpdate>& updates) {
  std::string existing;
  std::error_code ec;
  if (std::filesystem::exists(path, ec)) existing = read_file(path);
  write_file_atomically(path, updated_params_text(existing, path, updates));
}

}  // namespace boram
