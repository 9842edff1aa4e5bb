// What `boram report` leads with (issue 30, item 11): after the verdict, the
// identified values that matter (J, tau_f, K, R, I, l, each with its sigma
// and how it was measured), the validation overlay, the balance trace with
// its envelope and the margins; the full parameter table at the end. Checked
// in the page's XHTML and in headless Chromium at a phone's and a laptop's
// width (the first section starts on the first screen, nothing scrolls
// sideways). And the validation figure's caption names only what it plots
// (item 12).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cli_runner.hpp"
#include "svg_check.hpp"

namespace boram {
namespace report_lead_test {

using testing::read_text;
using testing::run_boram;
using testing::run_program;
using testing::source_path;
using testing::TempDir;

std::string data(const std::string& name) { return source_path("datasets/boram-paper/" + name); }

// The text of <section id="ID">...</section>.
std::string section(const std::string& page, const std::string& id) {
  const std::size_t at = page.find("<section id=\"" + id + "\">");
  if (at == std::string::npos) return "";
  return page.substr(at, page.find("</section>", at) - at);
}

std::vector<std::string> section_ids(const std::string& page) {
  std::vector<std::string> ids;
  const std::regex re("<section id=\"([a-z0-9-]+)\">");
  for (std::sregex_iterator it(page.begin(), page.end(), re), end; it != end; ++it) {
    ids.push_back((*it)[1]);
  }
  return ids;
}

// One report for every check here: the paper's robot, the validation run,
// the envelope.
class ReportLead : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    const auto r = run_boram({"report", data("robot.toml"), data("validation.csv"), "--envelope",
                              "-o", dir_->file("out")});
    exit_code_ = r.exit_code;
    err_ = r.err;
    page_ = read_text(dir_->file("out/report.html"));
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static TempDir* dir_;
  static int exit_code_;
  static std::string err_, page_;
};
TempDir* ReportLead::dir_ = nullptr;
int ReportLead::exit_code_ = -1;
std::string ReportLead::err_, ReportLead::page_;

TEST_F(ReportLead, TheFirstSectionIsTheValuesTheValidationTheBalanceAndTheMargins) {
  ASSERT_EQ(exit_code_, 0) << err_;
  const std::vector<std::string> ids = section_ids(page_);
  ASSERT_GE(ids.size(), 3u);
  EXPECT_EQ(ids.front(), "glance");
  // The full table last among the sections (before the inputs and what is missing).
  const auto params = std::find(ids.begin(), ids.end(), "parameters");
  ASSERT_NE(params, ids.end());
  for (auto it = params + 1; it != ids.end(); ++it) {
    EXPECT_TRUE(*it == "inputs" || *it == "missing") << *it << " after the parameter table";
  }
  const std::string glance = section(page_, "glance");
  // The six values, each with its value and how it was measured: robot.toml
  // gives them, with the line.
  for (const char* q : {"J \\(", "τ_f \\(", "K \\(", "R \\(", "I \\(", "l \\("}) {
    const std::regex row(
        std::string("<tr><td>") + q + "[^<]*</td><td class=\"num\">[0-9.e+-]+</td>" +
        "<td class=\"num\">[^<]*</td><td>[^<]*</td><td>given \\(robot\\.toml:[0-9]+\\)</td>");
    EXPECT_TRUE(std::regex_search(glance, row)) << q << "\n" << glance.substr(0, 3000);
  }
  // The validation overlay and the balance trace, whose caption gives the envelope.
  std::smatch m;
  EXPECT_EQ(testing::check_svg("<div>" + glance + "</section></div>").svg_elements, 2);
  EXPECT_NE(glance.find("Validation: the measured wheel speed"), std::string::npos);
  EXPECT_TRUE(std::regex_search(glance, m,
                                std::regex("its envelope, each alone from standing still: a tilt "
                                           "knock of [0-9.]+ rad")));
  EXPECT_NE(glance.find("phase margin"), std::string::npos);
  EXPECT_NE(glance.find("delay margin"), std::string::npos);
}

TEST_F(ReportLead, TheValidationCaptionNamesOnlyWhatIsPlotted) {
  ASSERT_EQ(exit_code_, 0) << err_;
  const std::string v = section(page_, "validation");
  ASSERT_FALSE(v.empty());
  const std::string caption = v.substr(v.find("<figcaption>"));
  const auto svg =
      testing::check_svg(v.substr(v.find("<svg"), v.find("</svg>") - v.find("<svg") + 6));
  if (caption.find("duty") != std::string::npos) {
    EXPECT_TRUE(svg.has_text("duty")) << caption;
  }
  EXPECT_TRUE(svg.has_text("ω")) << caption;
}

// --- headless Chromium (as tests/report_cli_test.cpp opens the page) ---

std::string find_chromium() {
  for (const char* p :
       {"/usr/bin/chromium", "/usr/lib/chromium/chromium", "/usr/bin/chromium-browser"}) {
    if (std::filesystem::exists(p)) return p;
  }
  return "";
}

// The DOM headless Chromium builds from `html_path` at `window_size`.
std::string dom_in_chromium(const std::string& html_path, const std::string& window_size) {
  TempDir profile;
  const auto r = run_program(
      "/usr/bin/timeout",
      {"60", find_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
       "--no-first-run", "--disable-background-networking", "--disable-component-update",
       "--disable-sync", "--user-data-dir=" + profile.path(), "--hide-scrollbars",
       "--window-size=" + window_size, "--dump-dom",
       "file://" + std::filesystem::absolute(html_path).string()});
  return r.out;
}

TEST_F(ReportLead, AtAPhonesAndALaptopsWidthTheValuesStartOnTheFirstScreen) {
  ASSERT_FALSE(find_chromium().empty()) << "install the Debian package chromium";
  ASSERT_EQ(exit_code_, 0) << err_;
  std::string page = page_;
  const std::string probe =
      "<script>\n"
      "const g = document.getElementById('glance').getBoundingClientRect();\n"
      "const p = document.getElementById('parameters').getBoundingClientRect();\n"
      "const t = document.querySelector('#glance table').getBoundingClientRect();\n"
      "document.body.setAttribute('data-lead', JSON.stringify({glance: g.top, table: t.top, "
      "params: p.top, screen: window.innerHeight, overflow: "
      "document.documentElement.scrollWidth - window.innerWidth}));\n"
      "</script>\n";
  page.insert(page.rfind("</body>"), probe);
  testing::write_text(dir_->file("out/probe.html"), page);
  for (const std::string size : {"390,844", "1366,768"}) {
    SCOPED_TRACE(size);
    const std::string dom = dom_in_chromium(dir_->file("out/probe.html"), size);
    std::smatch m;
    ASSERT_TRUE(std::regex_search(dom, m, std::regex("data-lead=\"([^\"]*)\""))) << dom.size();
    const nlohmann::json j =
        nlohmann::json::parse(std::regex_replace(m[1].str(), std::regex("&quot;"), "\""));
    EXPECT_LT(j["glance"].get<double>(), j["screen"].get<double>()) << j;
    EXPECT_LT(j["table"].get<double>(), j["screen"].get<double>()) << j;
    EXPECT_GT(j["params"].get<double>(), j["glance"].get<double>()) << j;
    EXPECT_LE(j["overflow"].get<double>(), 0) << j;
  }
}

}  // namespace report_lead_test
}  // namespace boram
