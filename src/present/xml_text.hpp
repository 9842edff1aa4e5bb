// Text for HTML and XML (the report page, the figures' SVG titles).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace boram {

// The length of the well-formed UTF-8 sequence at text[at] that XML 1.0 may
// hold (tab, newline, carriage return, U+0020 and above, not the surrogates
// nor U+FFFE and U+FFFF), or 0 when there is none there.
inline std::size_t xml_char_length(std::string_view text, std::size_t at) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned char>(text[i]); };
  const unsigned char b = byte(at);
  if (b < 0x80) return b >= 0x20 || b == '\t' || b == '\n' || b == '\r' ? 1 : 0;
  std::size_t n = 0;
  char32_t cp = 0, least = 0;
  if ((b & 0xE0) == 0xC0) {
    n = 2, cp = b & 0x1F, least = 0x80;
  } else if ((b & 0xF0) == 0xE0) {
    n = 3, cp = b & 0x0F, least = 0x800;
  } else if ((b & 0xF8) == 0xF0) {
    n = 4, cp = b & 0x07, least = 0x10000;
  } else {
    return 0;  // a continuation byte, or not UTF-8 at all
  }
  if (at + n > text.size()) return 0;
  for (std::size_t i = 1; i < n; ++i) {
    if ((byte(at + i) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (byte(at + i) & 0x3F);
  }
  const bool allowed = cp >= least && cp <= 0x10FFFF && !(cp >= 0xD800 && cp <= 0xDFFF) &&
                       cp != 0xFFFE && cp != 0xFFFF;
  return allowed ? n : 0;
}

// `text` with &, <, >, " escaped for HTML and XML, and every byte that XML
// 1.0 cannot hold (a control character other than tab, newline and carriage
// return, or a byte that is not well-formed UTF-8) replaced by U+FFFD, so
// that a file name or a message with such a byte still gives a well-formed
// page.
inline std::string xml_escaped(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t n = xml_char_length(text, i);
    if (n == 0) {
      out += "\xEF\xBF\xBD";  // U+FFFD REPLACEMENT CHARACTER
      ++i;
      continue;
    }
    switch (text[i]) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out.append(text.substr(i, n));
    }
    i += n;
  }
  return out;
}

}  // namespace boram
