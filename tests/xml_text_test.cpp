// The XML escaper (present/xml_text.hpp) against XML 1.0's Char production: what
// it lets through, expat (a conforming parser) accepts, whatever the input.
#include "present/xml_text.hpp"

#include <expat.h>
#include <gtest/gtest.h>

#include <string>

namespace boram {
namespace xml_text_test {

const std::string kReplacement = "\xEF\xBF\xBD";

bool well_formed(const std::string& xml) {
  XML_Parser parser = XML_ParserCreate("UTF-8");
  const bool ok =
      XML_Parse(parser, xml.data(), static_cast<int>(xml.size()), 1) != XML_STATUS_ERROR;
  XML_ParserFree(parser);
  return ok;
}

TEST(XmlText, EscapesMarkupAndKeepsTabsNewlinesAndUtf8) {
  EXPECT_EQ(xml_escaped("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
  EXPECT_EQ(xml_escaped("θ [rad]\tτ\r\n€ 𝜔"), "θ [rad]\tτ\r\n€ 𝜔");
}

TEST(XmlText, ReplacesWhatXml10CannotHold) {
  // Control characters other than tab, newline and carriage return.
  EXPECT_EQ(xml_escaped(std::string("a\x01z\x1b[0m\x7f", 8)),
            "a" + kReplacement + "z" + kReplacement + "[0m\x7f");
  EXPECT_EQ(xml_escaped(std::string("\0", 1)), kReplacement);
  // Bytes that are not well-formed UTF-8: a stray continuation byte, a
  // truncated sequence, an overlong '/', a surrogate, U+FFFF, above U+10FFFF.
  EXPECT_EQ(xml_escaped("\x80"), kReplacement);
  EXPECT_EQ(xml_escaped("\xCE"), kReplacement);
  EXPECT_EQ(xml_escaped("\xC0\xAF"), kReplacement + kReplacement);
  EXPECT_EQ(xml_escaped("\xED\xA0\x80"), kReplacement + kReplacement + kReplacement);
  EXPECT_EQ(xml_escaped("\xEF\xBF\xBF"), kReplacement + kReplacement + kReplacement);
  EXPECT_EQ(xml_escaped("\xF4\x90\x80\x80").size(), 4 * kReplacement.size());
}

// Every byte value, alone and after a lead byte: the escaped text always
// parses, and the raw text with a forbidden byte does not.
TEST(XmlText, EveryByteGivesAWellFormedDocument) {
  for (int b = 0; b < 256; ++b) {
    for (const std::string& prefix :
         {std::string(), std::string("\xCE"), std::string("\xE2\x82")}) {
      const std::string text = prefix + std::string(1, static_cast<char>(b)) + "x";
      EXPECT_TRUE(well_formed("<t>" + xml_escaped(text) + "</t>"))
          << b << " after " << prefix.size();
    }
  }
  EXPECT_FALSE(well_formed("<t>\x01</t>"));
}

}  // namespace xml_text_test
}  // namespace boram
