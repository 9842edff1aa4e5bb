#include "formats/header_text.hpp"

#include <fmt/format.h>

#include <cstdint>

namespace boram {
namespace {

std::string find_hash(const std::string& header, std::string_view macro) {
  const std::string tag = fmt::format("#define {} \"", macro);
  auto at = header.find(tag);
  if (at == std::string::npos) return {};
  auto start = at + tag.size();
  auto end = header.find('"', start);
  return end == std::string::npos ? std::string{} : header.substr(start, end - start);
}

std::string without_file_names(const std::string& text) {
  const std::string tag = "\n// Parameter files: ";
  const std::size_t at = text.find(tag);
  if (at == std::string::npos) return text;
  const std::size_t end = text.find('\n', at + 1);
  return text.substr(0, at) + (end == std::string::npos ? "" : text.substr(end));
}

}  // namespace

std::string float_literal(double value) {
  std::string text = fmt::format("{:.9g}", value);
  if (text.find_first_of(".en") == std::string::npos) text += ".0";
  return text + "f";
}

std::string fnv1a_hex(std::string_view text) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return fmt::format("{:016x}", h);
}

std::string header_staleness(const std::string& existing, const std::string& expected,
                             std::string_view hash_macro, std::string_view what) {
  if (without_file_names(existing) == without_file_names(expected)) return {};
  std::string have = find_hash(existing, hash_macro), want = find_hash(expected, hash_macro);
  if (have.empty()) return fmt::format("it is not a boram {} (no {})", what, hash_macro);
  if (have != want) {
    return fmt::format("it was made from other inputs (input hash {}, these inputs give {})", have,
                       want);
  }
  return "its inputs match but its text differs (edited by hand, or made by another version)";
}

}  // namespace boram
