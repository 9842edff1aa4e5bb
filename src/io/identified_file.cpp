#include "io/identified_file.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <filesystem>
#include <sstream>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/params.hpp"

namespace boram {
namespace {

// The table that holds `key` ("a.b.c" -> table a.b), created when missing.
toml::table& table_for(toml::table& root, const std::string& key, const std::string& path,
                       std::string& leaf) {
  toml::table* t = &root;
  std::size_t start = 0;
  for (std::size_t dot = key.find('.'); dot != std::string::npos; dot = key.find('.', start)) {
    const std::string part = key.substr(start, dot - start);
    auto [it, inserted] = t->emplace<toml::table>(part);
    (void)inserted;
    t = it->second.as_table();
    if (t == nullptr) {
      throw Error(fmt::format("{}: cannot write '{}': '{}' is a value, not a table", path, key,
                              key.substr(0, dot)));
    }
    start = dot + 1;
  }
  leaf = key.substr(start);
  return *t;
}

}  // namespace

void write_identified_values(const std::string& path, const std::vector<IdentifiedValue>& values,
                             const std::vector<std::pair<std::string, std::string>>& provenance) {
  toml::table root;
  if (std::filesystem::exists(path)) {
    const std::string text = read_file(path);
    ParamSet::parse(text, path);  // validates the format and every known key
    root = toml::parse(text, path);
  } else {
    root.insert("format", std::string(kParamsFormat));
  }
  std::string leaf;
  for (const IdentifiedValue& v : values) {
    table_for(root, v.key, path, leaf).insert_or_assign(leaf, v.value);
  }
  for (const auto& [key, value] : provenance) {
    table_for(root, key, path, leaf).insert_or_assign(leaf, value);
  }
  std::ostringstream out;
  out << "# Identified values, written by boram. Layer this file after the robot's own:\n"
         "#   boram gains robot.toml "
      << std::filesystem::path(path).filename().string() << "\n";
  out << toml::toml_formatter(
             root, toml::toml_formatter::default_flags & ~toml::format_flags::allow_literal_strings)
      << "\n";
  const std::string text = out.str();
  ParamSet::parse(text, path);  // what is written reads back
  write_file_atomically(path, text);
}

}  // namespace boram
