// `boram report` end to end: the page is well-formed, self-contained, records
// every input with its SHA-256 (checked against sha256sum) and the gains of
// `boram gains`; it opens in headless Chromium without console errors, and a
// screenshot of it is left in the build tree (its path is printed).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <regex>

#include "cli_runner.hpp"
#include "core/constants.hpp"
#include "formats/log.hpp"
#include "formats/trace_csv.hpp"
#include "svg_check.hpp"

namespace boram {
namespace report_cli_test {

using testing::check_svg;
using testing::read_text;
using testing::run_boram;
using testing::run_program;
using testing::source_path;
using testing::TempDir;

const std::string kPaperRobot = "datasets/boram-paper/robot.toml";

// A short synthetic drop-weight log (constant acceleration, then coasting).
std::string synthetic_log(const std::string& path) {
  Log log;
  log.experiment = "drop-weight";
  log.encoder_cpr = 128;
  log.set_meta("format", "boram-log/1");
  log.set_meta("experiment", "drop-weight");
  log.set_meta("encoder_cpr", "128");
  log.set_meta("sample_period_s", "0.002");
  log.set_meta("load_mass_kg", "0.059");
  log.set_meta("pulley_radius_m", "0.0293");
  for (int i = 0; i < 500; ++i) {
    double t = 0.002 * i;
    double theta = t < 0.5 ? 13.0 * t * t : 3.25 + 13.0 * (t - 0.5) - 1.75 * (t - 0.5) * (t - 0.5);
    log.t_s.push_back(t);
    log.seq.push_back(i);
    log.enc_left.push_back(static_cast<std::int64_t>(theta * 128 / (2 * kPi)));
  }
  write_log(path, log);
  return path;
}

std::string first_word(const std::string& s) { return s.substr(0, s.find_first_of(" \n")); }

// A log from `boram synth` on the paper's robot.
std::string synth(const TempDir& dir, const std::string& experiment, const std::string& name) {
  auto r = run_boram({"synth", source_path("experiments/" + experiment), "--plant",
                      source_path(kPaperRobot), "-o", dir.file(name)});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return dir.file(name);
}

TEST(ReportCli, PageIsWellFormedSelfContainedAndRecordsItsInputs) {
  TempDir dir;
  std::string log = synth(dir, "drop-weight.toml", "drop.csv");
  std::string ts = synth(dir, "torque-speed-31370.toml", "ts.csv");
  std::string robot = source_path(kPaperRobot);
  auto r = run_boram({"report", robot, log, ts, "-o", dir.file("out/"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["report"], dir.file("out/report.html"));
  std::string html = read_text(dir.file("out/report.html"));

  auto page = check_svg(html);  // the page is XML as well as HTML
  ASSERT_TRUE(page.well_formed) << page.error;
  EXPECT_EQ(page.root, "html");
  EXPECT_EQ(page.duplicate_id(), "") << "ids must be unique across inlined figures";
  EXPECT_GE(page.svg_elements, 1);
  EXPECT_FALSE(page.named("closed loop: eig(Ad - Bd K)").empty());

  // Self-contained: no scripts, stylesheets, images or frames from elsewhere.
  for (const char* banned :
       {"<script", "<link", "<img", "<iframe", "src=", "href=\"http", "@import", "url(http"}) {
    EXPECT_EQ(html.find(banned), std::string::npos) << banned;
  }

  // Every section: fits, gains, simulation (with its figures).
  std::string sections = j["sections"].dump();
  for (const char* id : {"parameters", "drop-weight", "torque-speed", "gains", "simulation"}) {
    EXPECT_NE(sections.find(id), std::string::npos) << id;
  }
  // drop-weight, torque-speed, gains, simulate, and the balance trace again at
  // the top (the "At a glance" section).
  EXPECT_EQ(page.svg_elements, 5);
  EXPECT_NE(html.find("class=\"verdict ok\""), std::string::npos);
  // The drop-weight values are those of `boram fit drop-weight` on the same log.
  auto dw = run_boram({"fit", "drop-weight", log, "--json"});
  ASSERT_EQ(dw.exit_code, 0) << dw.err;
  nlohmann::json dwj = nlohmann::json::parse(dw.out);
  for (const char* key : {"J_kgm2", "tau_f_Nm"}) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g ± ", dwj[key].get<double>());
    EXPECT_NE(html.find(buf), std::string::npos) << key << " " << buf;
  }

  // Each input with its SHA-256 as sha256sum computes it, and the version.
  for (const std::string& f : {robot, log, ts}) {
    auto sum = run_program("/usr/bin/sha256sum", {f});
    ASSERT_EQ(sum.exit_code, 0);
    EXPECT_NE(html.find(first_word(sum.out)), std::string::npos) << f;
  }
  EXPECT_NE(html.find("boram " BORAM_VERSION), std::string::npos);

  // The gains are those of `boram gains` on the same file.
  auto g = run_boram({"gains", robot, "--json"});
  ASSERT_EQ(g.exit_code, 0);
  nlohmann::json gains = nlohmann::json::parse(g.out);
  for (const auto& k : gains["K"]) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", k.get<double>());
    EXPECT_NE(html.find(buf), std::string::npos) << buf;
  }
  // Every parameter key is tabled.
  for (const char* key : {"motor.inertia_kgm2", "motor.friction_torque_Nm", "motor.resistance_ohm",
                          "motor.torque_constant_Nm_per_A", "body.mass_kg"}) {
    EXPECT_NE(html.find(key), std::string::npos) << key;
  }
}

// The page never shows an infinity or a NaN: the open-loop poles of the
// paper's robot (unstable at z = 1.186, its tilt, and z = 1, the wheel
// position) are described in words, the unstable one growing by e every
// Ts / ln|z| seconds.
TEST(ReportCli, PolesThatDoNotDecayAreDescribedInWordsNotInfinities) {
  TempDir dir;
  auto r = run_boram({"report", source_path(kPaperRobot), "-o", dir.file("out")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string html = read_text(dir.file("out/report.html"));
  for (const char* bad : {"∞", "NaN", ">inf<", ">nan<", " inf ", " nan "}) {
    EXPECT_EQ(html.find(bad), std::string::npos) << bad;
  }
  const std::size_t row = html.find("<td>open</td><td class=\"num\">1.186");
  ASSERT_NE(row, std::string::npos);
  const std::string unstable = html.substr(row, html.find("</tr>", row) - row);
  EXPECT_NE(unstable.find("(unstable)"), std::string::npos) << unstable;
  const std::size_t at = unstable.find("grows by e every ");
  ASSERT_NE(at, std::string::npos) << unstable;
  const double efold_s = std::stod(unstable.substr(at + 17));
  EXPECT_NEAR(efold_s, 0.02 / std::log(1.186017), 1e-4);
  EXPECT_NE(html.find("none: it neither grows nor decays"), std::string::npos);
  // A robot that falls (the simulated hardware, section 10's shift of the
  // centre of gravity): no final error and no settling, said in words.
  auto fell =
      run_boram({"report", source_path(kPaperRobot),
                 source_path("datasets/boram-paper/sim-hardware.toml"), "-o", dir.file("fell")});
  ASSERT_EQ(fell.exit_code, 0) << fell.err;
  const std::string fallen = read_text(dir.file("fell/report.html"));
  EXPECT_NE(fallen.find("FALLS at t = "), std::string::npos);
  for (const char* bad : {"∞", "NaN", ">inf<", ">nan<", " inf ", " nan "}) {
    EXPECT_EQ(fallen.find(bad), std::string::npos) << bad;
  }
  EXPECT_NE(fallen.find("none: it fell"), std::string::npos);
  EXPECT_NE(fallen.find("never within 2 %"), std::string::npos);
}

TEST(ReportCli, RefusesInputsWithoutParameters) {
  TempDir dir;
  std::string log = synthetic_log(dir.file("drop.csv"));
  auto r = run_boram({"report", log, "-o", dir.file("out")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind("error: ", 0), 0u) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("out/report.html")));
  auto usage = run_boram({"report", source_path(kPaperRobot)});  // no -o
  EXPECT_EQ(usage.exit_code, 2);
}

// --envelope: the page's envelope is `simulate --envelope`'s on the same
// files, and the paper's centre-of-gravity step is set against it.
TEST(ReportCli, TheEnvelopeIsSimulatesAndJudgesTheScenariosStep) {
  TempDir dir;
  auto r = run_boram(
      {"report", source_path(kPaperRobot), "--envelope", "-o", dir.file("out"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(nlohmann::json::parse(r.out)["sections"].dump().find("\"envelope\""),
            std::string::npos);
  auto sim = run_boram({"simulate", source_path(kPaperRobot), "--envelope", "--json"});
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  const nlohmann::json e = nlohmann::json::parse(sim.out)["envelope"];
  const std::string html = read_text(dir.file("out/report.html"));
  EXPECT_NE(html.find(fmt::format("a tilt knock of {:.3g} rad", e["max_tilt_rad"].get<double>())),
            std::string::npos);
  EXPECT_NE(html.find(fmt::format("a centre-of-gravity shift of {:.3g} rad",
                                  e["max_cg_shift_rad"].get<double>())),
            std::string::npos);
  // The paper's robot survives its own 0.1 rad step alone (0.143 rad).
  EXPECT_NE(html.find("The scenario's centre-of-gravity shift of 0.1 rad at 5 s is within"),
            std::string::npos);
}

// A log whose fit is refused: the page says so in its section, and stderr
// says so too, as the command itself would.
TEST(ReportCli, AFitThatIsRefusedIsSaidOnThePageAndOnStderr) {
  TempDir dir;
  Log log = read_log(synthetic_log(dir.file("drop.csv")));
  std::fill(log.enc_left.begin(), log.enc_left.end(), 0);  // the wheel never turned
  write_log(dir.file("still.csv"), log);
  auto r =
      run_boram({"report", source_path(kPaperRobot), dir.file("still.csv"), "-o", dir.file("out")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: report: Drop-weight fit: still.csv: the fit was refused, so the "
                       "page has no values from it: "),
            std::string::npos)
      << r.err;
  const std::string html = read_text(dir.file("out/report.html"));
  EXPECT_NE(html.find("The fit was refused, so no values are reported"), std::string::npos);
}

// The compiled firmware's run in simavr beside the host simulation: a trace
// as boram-simrig writes it, whose body lies at pi/2 from 2.5 s, gives the
// section, the verdict's "FALLS at t = 2.500 s" and an input row with its
// SHA-256; a trace that is not one is refused with its file and line.
TEST(ReportCli, ShowsTheFirmwaresRunBesideTheHostSimulation) {
  TempDir dir;
  std::vector<TraceRow> rows;
  for (int k = 0; k <= 300; ++k) {
    const double t = 0.01 * k;
    const double theta = k < 250 ? 0.05 * std::sin(3 * t) : 1.57079633;  // on the floor
    rows.push_back({t, 0.1 * t, theta, 0.1, 0, 1.5, 1.5, 0, 0});
  }
  testing::write_text(dir.file("fw.csv"), closed_loop_trace_csv(rows, false));
  auto r = run_boram({"report", source_path(kPaperRobot), "--firmware-trace", dir.file("fw.csv"),
                      "-o", dir.file("out"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  bool has_section = false;
  for (const auto& id : j["sections"]) has_section = has_section || id == "firmware";
  EXPECT_TRUE(has_section) << r.out;
  bool has_input = false;
  for (const auto& f : j["inputs"]) has_input = has_input || f["path"] == dir.file("fw.csv");
  EXPECT_TRUE(has_input) << r.out;
  const std::string html = read_text(dir.file("out/report.html"));
  EXPECT_NE(html.find("Firmware in simavr: FALLS at t = 2.500 s."), std::string::npos);
  EXPECT_NE(html.find("The compiled firmware in simavr"), std::string::npos);

  testing::write_text(dir.file("bad.csv"),
                      closed_loop_trace_header(false) + "\n0,0,0,0,0,0,0\n0.01,0,zero,0,0,0,0\n");
  auto bad = run_boram({"report", source_path(kPaperRobot), "--firmware-trace", dir.file("bad.csv"),
                        "-o", dir.file("out2")});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("bad.csv:3: column 3 = 'zero' is not a finite number"), std::string::npos)
      << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("out2/report.html")));
}

// --- headless Chromium ------------------------------------------------------

std::string find_chromium() {
  for (const char* p :
       {"/usr/bin/chromium", "/usr/lib/chromium/chromium", "/usr/bin/chromium-browser"}) {
    if (std::filesystem::exists(p)) return p;
  }
  return "";
}

struct BrowserRun {
  int exit_code = -1;
  std::string dom;                   // --dump-dom
  std::vector<std::string> console;  // messages the page logged
  std::string screenshot;
};

// Opens `html_path` in headless Chromium with a fresh profile, writes a
// screenshot to `screenshot` and returns the DOM it built and every console
// message (Chromium logs them as ":CONSOLE" lines with --enable-logging).
BrowserRun open_in_chromium(const std::string& html_path, const std::string& screenshot,
                            const std::string& window_size = "1000,1400") {
  BrowserRun out;
  std::string chromium = find_chromium();
  if (chromium.empty()) return out;
  TempDir profile;
  auto r = run_program(
      "/usr/bin/timeout",
      {"60", chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
       "--no-first-run", "--disable-background-networking", "--disable-component-update",
       "--disable-sync", "--user-data-dir=" + profile.path(), "--enable-logging=stderr", "--v=0",
       "--hide-scrollbars", "--window-size=" + window_size, "--screenshot=" + screenshot,
       "--dump-dom", "file://" + std::filesystem::absolute(html_path).string()});
  out.exit_code = r.exit_code;
  out.dom = r.out;
  out.screenshot = screenshot;
  std::regex console_line(":CONSOLE[^\\]]*\\] (.*)");
  std::smatch m;
  std::string line;
  std::istringstream err(r.err);
  while (std::getline(err, line)) {
    if (std::regex_search(line, m, console_line)) out.console.push_back(m[1]);
  }
  return out;
}

std::string test_output_dir() {
  std::string dir = std::filesystem::path(BORAM_EXE).parent_path().string() + "/test-output";
  std::filesystem::create_directories(dir);
  return dir;
}

TEST(ReportCli, OpensInHeadlessChromiumWithoutErrorsAndLeavesAScreenshot) {
  ASSERT_FALSE(find_chromium().empty())
      << "headless Chromium is needed: install the Debian package chromium (scripts/setup.sh)";
  TempDir dir;
  std::string log = synth(dir, "drop-weight.toml", "drop.csv");
  std::string out_dir = test_output_dir();
  auto r = run_boram({"report", source_path(kPaperRobot), log, "-o", out_dir});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string shot = out_dir + "/report-screenshot.png";
  std::filesystem::remove(shot);
  BrowserRun b = open_in_chromium(out_dir + "/report.html", shot);
  ASSERT_EQ(b.exit_code, 0) << "chromium failed";
  for (const std::string& c : b.console) ADD_FAILURE() << "console: " << c;
  // The browser built the page: its title, the sections and the inline figure.
  EXPECT_NE(b.dom.find("<h1>boram report: robot.toml; drop.csv"), std::string::npos);
  EXPECT_NE(b.dom.find("id=\"gains\""), std::string::npos);
  EXPECT_NE(b.dom.find("<svg"), std::string::npos);
  // The screenshot is a PNG of the window's width, and not an empty page.
  std::string png = read_text(shot);
  ASSERT_GT(png.size(), 24u) << shot;
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_GT(png.size(), 30000u) << "screenshot looks blank";
  std::cout << "report: " << out_dir << "/report.html\nscreenshot: " << shot << std::endl;
  RecordProperty("screenshot", shot);
}

// The page at a phone's width (390 px) and a laptop's (1366 px), measured
// by the browser itself (a script added to a copy of the page): the page
// never scrolls sideways (wide tables scroll in their own box), no number
// breaks across lines, and no one-word header ("unit") is split.
TEST(ReportCli, ReadsAtAPhonesAndALaptopsWidthWithoutBrokenNumbersOrSidewaysScrolling) {
  ASSERT_FALSE(find_chromium().empty()) << "install the Debian package chromium";
  TempDir dir;
  auto r = run_boram(
      {"report", source_path(kPaperRobot), source_path("datasets/boram-paper/sim-hardware.toml"),
       source_path("datasets/boram-paper/torque-speed-31370.csv"), "-o", dir.file("out")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string page = read_text(dir.file("out/report.html"));
  const std::string probe =
      "<script>\n"
      "const r = {overflow: document.documentElement.scrollWidth - window.innerWidth, "
      "broken: [], cells: 0};\n"
      "for (const c of document.querySelectorAll('td.num, th')) {\n"
      "  r.cells++;\n"
      "  const range = document.createRange(); range.selectNodeContents(c);\n"
      "  const lines = new Set([...range.getClientRects()].map(x => Math.round(x.top))).size;\n"
      "  const words = c.textContent.trim().split(/\\s+/).length;\n"
      "  if ((c.tagName === 'TD' || words === 1) && lines > 1) r.broken.push(c.textContent);\n"
      "}\n"
      "document.body.setAttribute('data-layout', JSON.stringify(r));\n"
      "</script>\n";
  page.insert(page.rfind("</body>"), probe);
  testing::write_text(dir.file("out/probe.html"), page);
  for (const std::string size : {"390,844", "1366,768"}) {
    SCOPED_TRACE(size);
    BrowserRun b = open_in_chromium(dir.file("out/probe.html"), dir.file("shot.png"), size);
    ASSERT_EQ(b.exit_code, 0);
    for (const std::string& c : b.console) ADD_FAILURE() << "console: " << c;
    std::smatch m;
    ASSERT_TRUE(std::regex_search(b.dom, m, std::regex("data-layout=\"([^\"]*)\"")));
    const std::string json = std::regex_replace(m[1].str(), std::regex("&quot;"), "\"");
    const nlohmann::json layout = nlohmann::json::parse(json);
    EXPECT_GT(layout["cells"].get<int>(), 50) << json;
    EXPECT_LE(layout["overflow"].get<int>(), 0) << json;
    EXPECT_TRUE(layout["broken"].empty()) << json;
  }
}

// The check above can fail: a page with script errors is caught.
TEST(ReportCli, ChromiumConsoleErrorsAreCaught) {
  ASSERT_FALSE(find_chromium().empty()) << "install the Debian package chromium";
  TempDir dir;
  testing::write_text(dir.file("bad.html"),
                      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"/><title>bad</title>"
                      "</head><body><p>x</p><script>throw new Error('boram-probe');</script>"
                      "</body></html>");
  BrowserRun b = open_in_chromium(dir.file("bad.html"), dir.file("bad.png"));
  ASSERT_EQ(b.exit_code, 0);
  ASSERT_EQ(b.console.size(), 1u);
  EXPECT_NE(b.console[0].find("boram-probe"), std::string::npos) << b.console[0];
}

}  // namespace report_cli_test
}  // namespace boram
