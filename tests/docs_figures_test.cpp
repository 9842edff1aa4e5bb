// The docs' figures that the build decides, checked against the build (issue
// 30, item 13) rather than copied by hand: each firmware's flash and static
// RAM (from the ELF's own section headers, as avr-size counts them: flash
// .text + .data, RAM .data + .bss), the gains header's layout version (from
// a header `boram gains` writes), and the divider gain's standard deviation
// that the docs and the scripts pass to `fit back-emf`. A failure names the
// file and gives the text the build says.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "cli_runner.hpp"

namespace boram {
namespace docs_figures_test {

using testing::read_text;
using testing::run_boram;
using testing::source_path;
using testing::TempDir;

// Every docs/*.md and README.md, by path relative to the source tree.
std::vector<std::string> doc_files() {
  std::vector<std::string> out = {"README.md"};
  for (const auto& e : std::filesystem::directory_iterator(source_path("docs"))) {
    if (e.path().extension() == ".md") out.push_back("docs/" + e.path().filename().string());
  }
  return out;
}

TEST(DocsFigures, EveryGainsHeaderVersionTheDocsNameIsTheOneWritten) {
  TempDir dir;
  const auto r =
      run_boram({"gains", source_path("datasets/boram-paper/robot.toml"), "-o", dir.file("g.h")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::smatch m;
  const std::string header = read_text(dir.file("g.h"));
  ASSERT_TRUE(
      std::regex_search(header, m, std::regex(R"(#define BORAM_GAINS_HEADER_VERSION (\d+))")));
  const std::string version = m[1];
  // "header version N", and the formats table's "layout version of this header (N;".
  const std::regex named(R"((?:header version|layout version of this header \()\s*(\d+))");
  int seen = 0;
  for (const std::string& doc : doc_files()) {
    const std::string text = read_text(source_path(doc));
    for (std::sregex_iterator it(text.begin(), text.end(), named), end; it != end; ++it) {
      ++seen;
      EXPECT_EQ((*it)[1].str(), version)
          << doc << ": \"" << (*it)[0].str() << "\": the gains header is version " << version;
    }
  }
  EXPECT_GE(seen, 1) << "docs/formats.md names the header's version";
}

// One value of --divider-gain-stddev wherever a user is shown the command
// (docs, README, the scripts that make the bundled outputs).
TEST(DocsFigures, OneDividerGainStddevInTheDocsAndTheScripts) {
  std::vector<std::string> files = doc_files();
  for (const auto& e : std::filesystem::directory_iterator(source_path("scripts"))) {
    if (e.path().extension() == ".sh") files.push_back("scripts/" + e.path().filename().string());
  }
  const std::regex flag(R"(--divider-gain-stddev\s+([0-9.eE+-]+))");
  std::set<std::string> values;
  std::string where;
  for (const std::string& f : files) {
    const std::string text = read_text(source_path(f));
    for (std::sregex_iterator it(text.begin(), text.end(), flag), end; it != end; ++it) {
      values.insert((*it)[1].str());
      where += f + ": " + (*it)[0].str() + "\n";
    }
  }
  EXPECT_EQ(values.size(), 1u) << where;
}

#ifdef BORAM_HAVE_SIMULATED_BOARD

struct Size {
  std::uint64_t flash = 0, ram = 0;
};

// Flash and static RAM of an AVR ELF (32-bit, little-endian) from its
// section headers: flash = .text + .data, RAM = .data + .bss.
Size elf_size(const std::string& path) {
  const std::string b = read_text(path);
  auto u16 = [&](std::size_t at) {
    return static_cast<std::uint32_t>(static_cast<unsigned char>(b.at(at))) |
           static_cast<std::uint32_t>(static_cast<unsigned char>(b.at(at + 1))) << 8;
  };
  auto u32 = [&](std::size_t at) { return u16(at) | u16(at + 2) << 16; };
  EXPECT_EQ(b.substr(0, 4),
            "\x7f"
            "ELF")
      << path;
  EXPECT_EQ(b.at(4), 1) << path << ": not a 32-bit ELF";
  const std::uint32_t shoff = u32(0x20), shentsize = u16(0x2E), shnum = u16(0x30),
                      shstrndx = u16(0x32);
  const std::uint32_t strtab = u32(shoff + shstrndx * shentsize + 16);
  Size s;
  for (std::uint32_t i = 0; i < shnum; ++i) {
    const std::size_t h = shoff + i * shentsize;
    const std::string name = b.c_str() + strtab + u32(h);
    const std::uint32_t size = u32(h + 20);
    if (name == ".text") s.flash += size;
    if (name == ".data") {
      s.flash += size;
      s.ram += size;
    }
    if (name == ".bss") s.ram += size;
  }
  return s;
}

// The doc's text with every run of white space one blank (a figure may be
// broken across lines).
std::string flowed(const std::string& text) {
  std::string out;
  for (char c : text) {
    const bool blank = c == ' ' || c == '\n' || c == '\t';
    if (blank && !out.empty() && out.back() == ' ') continue;
    out += blank ? ' ' : c;
  }
  return out;
}

void expect_doc_says(const std::string& doc, const std::string& text) {
  EXPECT_NE(flowed(read_text(source_path(doc))).find(text), std::string::npos)
      << doc << " should say, as the build has it:\n  " << text;
}

TEST(DocsFigures, TheFirmwaresFlashAndRamAreTheBuilds) {
  const Size logger = elf_size(BORAM_FIRMWARE_LOGGER_ELF);
  const Size logger_328p = elf_size(BORAM_FIRMWARE_LOGGER_328P_ELF);
  const Size logger_tb6612 = elf_size(BORAM_FIRMWARE_LOGGER_TB6612_ELF);
  expect_doc_says("docs/firmware.md",
                  fmt::format("**flash {} bytes, static RAM {} bytes** on the ATmega168",
                              logger.flash, logger.ram));
  expect_doc_says(
      "docs/firmware.md",
      fmt::format("{} / {} on the ATmega328P, {} / {} with the TB6612 wiring", logger_328p.flash,
                  logger_328p.ram, logger_tb6612.flash, logger_tb6612.ram));
  const Size balance = elf_size(BORAM_FIRMWARE_BALANCE_ELF);
  const Size scenario = elf_size(BORAM_FIRMWARE_BALANCE_SCENARIO_ELF);
  expect_doc_says("docs/balancing.md", fmt::format("flash {} of 14336 bytes, static RAM {} of 768",
                                                   balance.flash, balance.ram));
  expect_doc_says("docs/balancing.md",
                  fmt::format("(the scenario build: {}, {})", scenario.flash, scenario.ram));
}

#endif

}  // namespace docs_figures_test
}  // namespace boram
