#include "formats/identified_params.hpp"

#include <fmt/format.h>
#include <sys/stat.h>
#include <toml++/toml.h>

#include <cmath>
#include <sstream>

#include "core/error.hpp"
#include "formats/atomic_file.hpp"
#include "formats/params.hpp"

namespace boram {
namespace {

constexpr std::string_view kHeader =
    "# Identified parameters, written by boram (boram fit ... --write-params).\n"
    "# Layer this file after the hand-written one: boram gains robot.toml THIS_FILE.\n"
    "# Each fit rewrites only its own keys and its [provenance.*] table.\n";

bool is_bare_key(std::string_view k) {
  if (k.empty()) return false;
  for (char c : k) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  }
  return true;
}

std::string key_text(std::string_view k) {
  if (is_bare_key(k)) return std::string(k);
  std::ostringstream out;
  out << toml::value<std::string>(std::string(k));
  return out.str();
}

// Doubles as the shortest text that reads back the same, still a TOML float.
std::string value_text(const toml::node& node) {
  if (auto f = node.as_floating_point()) {
    const double v = f->get();
    if (std::isnan(v)) return "nan";
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    std::string s = fmt::format("{}", v);
    if (s.find_first_of(".e") == std::string::npos) s += ".0";
    return s;
  }
  std::ostringstream out;
  node.visit([&out](auto&& v) { out << v; });
  return out.str();
}

void emit(const toml::table& table, const std::string& path, std::string& out) {
  for (auto&& [k, node] : table) {
    if (node.is_table()) continue;
    out += fmt::format("{} = {}\n", key_text(k.str()), value_text(node));
  }
  for (auto&& [k, node] : table) {
    const toml::table* sub = node.as_table();
    if (sub == nullptr) continue;
    const std::string name = path.empty() ? key_text(k.str()) : path + "." + key_text(k.str());
    bool has_leaf = false;
    for (auto&& [k2, n2] : *sub) has_leaf = has_leaf || !n2.is_table();
    if (has_leaf) out += fmt::format("\n[{}]\n", name);
    emit(*sub, name, out);
  }
}

toml::table& subtable(toml::table& t, std::string_view name) {
  if (!t.contains(name) || !t[name].is_table()) t.insert_or_assign(name, toml::table{});
  return *t[name].as_table();
}

}  // namespace

std::optional<std::string> identified_params_refusal(const std::string& existing,
                                                     const std::string& path) {
  if (existing.find_first_not_of(" \t\r\n") == std::string::npos) return std::nullopt;
  try {
    ParamSet::parse(existing, path);  // a boram parameter file, valid as such
  } catch (const Error& e) {
    return fmt::format(
        "{} (not rewriting it: --write-params updates only boram's own files of identified "
        "values)",
        e.what());
  }
  toml::table root = toml::parse(existing, path);
  if (!root.contains("provenance")) {
    return fmt::format(
        "{}: has no [provenance] table, so it is not a file of identified values written by "
        "boram; not rewriting it (write to a new file, e.g. identified.toml, and layer it: "
        "boram gains {} identified.toml)",
        path, path);
  }
  return std::nullopt;
}

std::string updated_identified_params(const std::optional<std::string>& existing,
                                      const std::string& path, const IdentifiedUpdate& update) {
  toml::table root;
  if (existing && existing->find_first_not_of(" \t\r\n") != std::string::npos) {
    if (auto why = identified_params_refusal(*existing, path)) throw Error(*why);
    root = toml::parse(*existing, path);
  }
  root.insert_or_assign("format", std::string(kParamsFormat));
  // "drive_model.left.resistance_ohm" goes into [drive_model.left].
  auto put = [&root](const std::string& key, auto value) {
    toml::table* t = &root;
    std::size_t start = 0;
    for (auto dot = key.find('.'); dot != std::string::npos; dot = key.find('.', start)) {
      t = &subtable(*t, std::string_view(key).substr(start, dot - start));
      start = dot + 1;
    }
    t->insert_or_assign(key.substr(start), value);
  };
  for (const auto& [key, value] : update.values) put(key, value);
  for (const auto& [key, value] : update.strings) put(key, value);
  for (const auto& [key, value] : update.integers) put(key, value);
  toml::table prov;
  for (const auto& [key, value] : update.provenance) {
    std::visit([&prov, &k = key](auto&& v) { prov.insert_or_assign(k, v); }, value);
  }
  subtable(root, "provenance").insert_or_assign(update.provenance_name, std::move(prov));

  std::string out(kHeader);
  out += fmt::format("format = \"{}\"\n", kParamsFormat);
  toml::table rest = root;
  rest.erase("format");
  emit(rest, "", out);
  ParamSet::parse(out, path);  // what we write reads back as a parameter file
  return out;
}

void write_identified_params(const std::string& path, const IdentifiedUpdate& update) {
  std::optional<std::string> existing;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) existing = read_file(path);
  write_file_atomically(path, updated_identified_params(existing, path, update));
}

}  // namespace boram
