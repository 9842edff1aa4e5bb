// Text for HTML and XML (the report page, the figures' SVG titles).
#pragma once

#include <string>
#include <string_view>

namespace boram {

// `text` with &, <, >, " escaped for HTML and XML.
inline std::string xml_escaped(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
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
        out += c;
    }
  }
  return out;
}

}  // namespace boram
