#include "formats/toml_fields.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <sstream>

#include "core/error.hpp"
#include "core/plausible.hpp"
#include "formats/atomic_file.hpp"

namespace boram {

std::string toml_value_text(const toml::node& node) {
  if (const toml::array* array = node.as_array()) {
    std::string out = "[";
    for (std::size_t i = 0; i < array->size(); ++i) {
      out += (i ? ", " : "") + toml_value_text(*array->get(i));
    }
    return out + "]";
  }
  std::ostringstream out;
  node.visit([&out](auto&& n) {
    if constexpr (toml::is_string<decltype(n)>) {
      out << '"' << n.get() << '"';
    } else if constexpr (toml::is_floating_point<decltype(n)>) {
      out << fmt::format("{}", n.get());
    } else {
      out << n;
    }
  });
  return out.str();
}

TomlFields TomlFields::parse(std::string_view text, const std::string& name) {
  TomlFields f;
  f.name_ = name;
  try {
    f.table_ = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}: not a valid TOML file: {}", name, e.source().begin.line,
                            e.description()));
  }
  return f;
}

TomlFields TomlFields::load(const std::string& path) {
  std::string text;
  try {
    text = read_file(path);
  } catch (const Error&) {
    throw Error(fmt::format("{}: cannot open file", path));
  }
  if (text.find('\0') != std::string::npos) {
    throw Error(fmt::format("{}: not a text file (contains a NUL byte)", path));
  }
  return parse(text, path);
}

bool TomlFields::has(std::string_view key) const { return table_.contains(key); }

std::string TomlFields::where(std::string_view key) const {
  const toml::node* node = table_.get(key);
  if (node == nullptr) return name_;
  return fmt::format("{}:{}", name_, node->source().begin.line);
}

void TomlFields::reject(std::string_view key, std::string_view why) const {
  const toml::node* node = table_.get(key);
  if (node == nullptr) throw Error(fmt::format("{}: key '{}': {}", name_, key, why));
  throw Error(fmt::format("{}:{}: key '{}' = {}: {}", name_, node->source().begin.line, key,
                          toml_value_text(*node), why));
}

namespace {

std::optional<double> as_number(const toml::node& node) {
  if (auto i = node.as_integer()) return static_cast<double>(i->get());
  if (auto f = node.as_floating_point()) return f->get();
  return std::nullopt;
}

}  // namespace

std::optional<double> TomlFields::number(std::string_view key, Sign sign) const {
  const toml::node* node = table_.get(key);
  if (node == nullptr) return std::nullopt;
  std::optional<double> v = as_number(*node);
  if (!v) reject(key, "must be a number");
  if (!std::isfinite(*v)) reject(key, "must be finite");
  if (sign == Sign::kPositive && !(*v > 0)) reject(key, "must be positive");
  if (sign == Sign::kNonNegative && *v < 0) reject(key, "must not be negative");
  return v;
}

std::optional<std::string> TomlFields::string(std::string_view key) const {
  const toml::node* node = table_.get(key);
  if (node == nullptr) return std::nullopt;
  if (!node->is_string()) reject(key, "must be a string");
  return std::string(node->as_string()->get());
}

std::optional<std::vector<double>> TomlFields::numbers(std::string_view key, Sign sign) const {
  const toml::node* node = table_.get(key);
  if (node == nullptr) return std::nullopt;
  const toml::array* array = node->as_array();
  if (array == nullptr) reject(key, "must be an array of numbers");
  std::vector<double> out;
  for (auto&& item : *array) {
    std::optional<double> v = as_number(item);
    if (!v || !std::isfinite(*v)) reject(key, "must be an array of finite numbers");
    if (sign == Sign::kPositive && !(*v > 0)) reject(key, "every value must be positive");
    if (sign == Sign::kNonNegative && *v < 0) reject(key, "no value may be negative");
    out.push_back(*v);
  }
  return out;
}

std::optional<double> TomlFields::plausible_number(std::string_view key, std::string_view quantity,
                                                   Sign sign) const {
  std::optional<double> v = number(key, sign);
  if (v) {
    if (auto why = implausible(quantity, *v)) reject(key, *why);
  }
  return v;
}

double TomlFields::required_plausible_number(std::string_view key, std::string_view quantity,
                                             Sign sign) const {
  if (auto v = plausible_number(key, quantity, sign)) return *v;
  throw Error(fmt::format("{}: missing required key '{}'", name_, key));
}

double TomlFields::required_number(std::string_view key, Sign sign) const {
  if (auto v = number(key, sign)) return *v;
  throw Error(fmt::format("{}: missing required key '{}'", name_, key));
}

std::string TomlFields::required_string(std::string_view key) const {
  if (auto v = string(key)) return *v;
  throw Error(fmt::format("{}: missing required key '{}'", name_, key));
}

std::vector<std::string> TomlFields::unknown_keys(
    const std::vector<std::string_view>& known) const {
  std::vector<std::pair<int, std::string>> unknown;
  for (auto&& [k, node] : table_) {
    if (std::find(known.begin(), known.end(), k.str()) == known.end()) {
      unknown.emplace_back(static_cast<int>(node.source().begin.line), std::string(k.str()));
    }
  }
  return unknown_key_warnings(name_, std::move(unknown),
                              std::vector<std::string>(known.begin(), known.end()));
}

namespace {

std::atomic<bool> g_unknown_keys_allowed{false};

// Edits (insertions, deletions, substitutions) between two names.
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace

void set_unknown_keys_allowed(bool allowed) { g_unknown_keys_allowed = allowed; }
bool unknown_keys_allowed() { return g_unknown_keys_allowed; }

std::string nearest_name(std::string_view name, const std::vector<std::string>& known) {
  std::string closest;
  std::size_t best = 0;
  for (const std::string& k : known) {
    const std::size_t d = edit_distance(name, k);
    if (closest.empty() || d < best) {
      best = d;
      closest = k;
    }
  }
  // Near: at most a third of the name wrong.
  if (closest.empty() || best * 3 > std::max<std::size_t>(name.size(), 3)) return "";
  return closest;
}

std::vector<std::string> unknown_key_warnings(const std::string& file,
                                              std::vector<std::pair<int, std::string>> keys,
                                              const std::vector<std::string>& known) {
  std::stable_sort(keys.begin(), keys.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::string> out;
  for (const auto& [line, key] : keys) {
    if (!unknown_keys_allowed()) {
      const std::string near = nearest_name(key, known);
      throw Error(fmt::format(
          "{}:{}: unknown key '{}'{}; a misspelt key would leave its value unset (give "
          "--allow-unknown-keys to ignore unknown keys)",
          file, line, key, near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near)));
    }
    out.push_back(fmt::format("{}:{}: unknown key '{}' ignored", file, line, key));
  }
  return out;
}

}  // namespace boram
