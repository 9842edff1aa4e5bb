#include "present/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "core/control.hpp"
#include "present/xml_text.hpp"

namespace boram::report {
namespace {

constexpr const char* kStyle = R"(
:root { color-scheme: light; --ink: #1b1b1b; --muted: #5b5b5b; --rule: #d0d0d0;
        --ok: #0b6e4f; --bad: #a4262c; --band: #f4f6f8; }
* { box-sizing: border-box; }
body { font-family: "DejaVu Sans", system-ui, sans-serif; color: var(--ink); margin: 0 auto;
       max-width: 60rem; padding: 1.2rem 1.4rem 3rem; line-height: 1.45; font-size: 15px; }
h1 { font-size: 1.6rem; margin: 0 0 .2rem; }
h2 { font-size: 1.25rem; margin: 2rem 0 .6rem; padding-bottom: .2rem;
     border-bottom: 2px solid var(--rule); }
p.meta { color: var(--muted); margin: 0 0 1rem; }
nav ol { columns: 2; margin: .4rem 0 1rem; }
.verdict { padding: .7rem 1rem; border-radius: 6px; font-weight: bold; margin: 1rem 0; }
.verdict.ok { background: #e3f4ec; color: var(--ok); border: 1px solid var(--ok); }
.verdict.bad { background: #fbe9ea; color: var(--bad); border: 1px solid var(--bad); }
table { border-collapse: collapse; margin: .6rem 0 1.2rem; width: 100%; font-size: .92rem; }
caption { text-align: left; font-weight: bold; padding: .2rem 0 .4rem; }
th, td { border-bottom: 1px solid var(--rule); padding: .28rem .5rem; text-align: left;
         vertical-align: top; overflow-wrap: normal; word-break: normal; }
th { background: var(--band); white-space: nowrap; }
p.meta code, figcaption code { overflow-wrap: anywhere; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap;
         font-family: "DejaVu Sans Mono", monospace; }
div.table { overflow-x: auto; margin: .6rem 0 1.2rem; }
div.table table { margin: 0; }
td.hash { font-family: "DejaVu Sans Mono", monospace; font-size: .8rem; word-break: break-all; }
figure { margin: 1rem 0 1.6rem; break-inside: avoid; }
figure svg { display: block; width: 100%; height: auto; max-width: 900px;
             border: 1px solid var(--rule); }
figcaption { color: var(--muted); font-size: .9rem; margin-top: .3rem; }
ul.missing li { color: var(--muted); }
@media (max-width: 40rem) { nav ol { columns: 1; } }
@media print { body { max-width: none; font-size: 11pt; } h2 { break-after: avoid; }
               table, figure { break-inside: avoid; } }
)";

std::string num(double v) {
  if (!std::isfinite(v)) return std::isnan(v) ? "NaN" : (v > 0 ? "∞" : "−∞");
  return fmt::format("{:.6g}", v);
}

std::string table_html(const Table& t) {
  // In a scrolling box: a table wider than a phone's screen scrolls rather
  // than breaking its words and numbers.
  std::string out = "<div class=\"table\"><table>\n";
  if (!t.caption.empty()) out += "<caption>" + escaped(t.caption) + "</caption>\n";
  out += "<thead><tr>";
  for (const std::string& h : t.header) out += "<th>" + escaped(h) + "</th>";
  out += "</tr></thead>\n<tbody>\n";
  for (const auto& row : t.rows) {
    out += "<tr>";
    for (std::size_t c = 0; c < row.size(); ++c) {
      bool numeric = c < t.numeric.size() && t.numeric[c];
      out += numeric ? "<td class=\"num\">" : "<td>";
      out += escaped(row[c]) + "</td>";
    }
    out += "</tr>\n";
  }
  return out + "</tbody>\n</table></div>\n";
}

bool is_id_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
         c == '_';
}

}  // namespace

std::string escaped(std::string_view text) { return xml_escaped(text); }

std::string inline_svg(std::string_view svg, const std::string& prefix) {
  std::string s(svg);
  // Drop the XML declaration and any DOCTYPE: the page declares its own.
  auto start = s.find("<svg");
  if (start != std::string::npos) s.erase(0, start);
  // Prefix ids and the references to them: id="X", id='X', href="#X",
  // href='#X', url(#X).
  std::string out;
  out.reserve(s.size() + s.size() / 20);
  for (std::size_t i = 0; i < s.size();) {
    auto starts = [&](const char* pat) { return s.compare(i, std::strlen(pat), pat) == 0; };
    bool boundary =
        i > 0 && (s[i - 1] == ' ' || s[i - 1] == '\t' || s[i - 1] == '\n' || s[i - 1] == ':');
    const char* hit = nullptr;
    if (boundary) {
      for (const char* pat : {"id=\"", "id='", "href=\"#", "href='#"}) {
        if (starts(pat)) {
          hit = pat;
          break;
        }
      }
    }
    if (!hit && starts("url(#")) hit = "url(#";
    if (hit) {
      out += hit;
      i += std::strlen(hit);
      if (i < s.size() && is_id_char(s[i])) out += prefix;
      continue;
    }
    out += s[i++];
  }
  return out;
}

std::string unit_of_key(std::string_view key) {
  std::string_view k = key;
  if (k.size() > 7 && k.substr(k.size() - 7) == "_stddev") k.remove_suffix(7);
  struct Suffix {
    std::string_view suffix, unit;
  };
  // Longest suffixes first.
  static const Suffix kUnits[] = {
      {"_Nm_per_A", "N·m/A"}, {"_m_s2", "m/s²"}, {"_kgm2", "kg·m²"}, {"_ohm", "Ω"},
      {"_rad_s", "rad/s"},    {"_Nm", "N·m"},    {"_kg", "kg"},      {"_hz", "Hz"},
      {"_rad", "rad"},        {"_m", "m"},       {"_V", "V"},        {"_s", "s"},
  };
  for (const Suffix& s : kUnits) {
    if (k.size() > s.suffix.size() && k.substr(k.size() - s.suffix.size()) == s.suffix) {
      return std::string(s.unit);
    }
  }
  return "";
}

std::string html(const Page& page) {
  std::string out;
  out += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n";
  out += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"/>\n";
  out += "<meta name=\"generator\" content=\"boram " + escaped(page.version) + "\"/>\n";
  out += "<title>" + escaped(page.title) + "</title>\n<style>" + kStyle + "</style>\n";
  out += "</head>\n<body>\n";
  out += "<h1>" + escaped(page.title) + "</h1>\n";
  out += "<p class=\"meta\">boram " + escaped(page.version) + " · generated " +
         escaped(page.generated_utc) + " · <code>" + escaped(page.command_line) + "</code></p>\n";
  if (page.verdict.present) {
    out += std::string("<div class=\"verdict ") + (page.verdict.ok ? "ok" : "bad") + "\">" +
           escaped(page.verdict.text) + "</div>\n";
  }
  int figure_number = 0;
  auto section_html = [&](const Section& s) {
    out += "<section id=\"" + escaped(s.id) + "\">\n<h2>" + escaped(s.title) + "</h2>\n";
    for (const std::string& p : s.paragraphs) out += "<p>" + escaped(p) + "</p>\n";
    for (const Table& t : s.tables) out += table_html(t);
    for (const Figure& f : s.figures) {
      ++figure_number;
      out += "<figure>\n";
      out += inline_svg(f.svg, fmt::format("f{}-", figure_number));
      out += fmt::format("\n<figcaption>Figure {}. {}</figcaption>\n</figure>\n", figure_number,
                         escaped(f.caption));
    }
    out += "</section>\n";
  };
  // The page's summary (glance_section) comes straight after the verdict,
  // ahead of the contents, so that it is on the first screen of a phone.
  const bool lead = !page.sections.empty() && page.sections.front().id == "glance";
  if (lead) section_html(page.sections.front());
  out += "<nav><ol>\n";
  for (const Section& s : page.sections) {
    out += "<li><a href=\"#" + escaped(s.id) + "\">" + escaped(s.title) + "</a></li>\n";
  }
  out += "<li><a href=\"#inputs\">Inputs and provenance</a></li>\n";
  if (!page.missing.empty()) out += "<li><a href=\"#missing\">Not in this report</a></li>\n";
  out += "</ol></nav>\n";
  for (std::size_t i = lead ? 1 : 0; i < page.sections.size(); ++i) section_html(page.sections[i]);

  Table inputs;
  inputs.caption = "Files that produced this report";
  inputs.header = {"file", "kind", "contents", "bytes", "SHA-256"};
  inputs.numeric = {false, false, false, true, false};
  out += "<section id=\"inputs\">\n<h2>Inputs and provenance</h2>\n";
  out += "<div class=\"table\"><table>\n<caption>" + escaped(inputs.caption) +
         "</caption>\n<thead><tr>";
  for (const std::string& h : inputs.header) out += "<th>" + escaped(h) + "</th>";
  out += "</tr></thead>\n<tbody>\n";
  for (const InputFile& f : page.inputs) {
    out += "<tr><td>" + escaped(f.path) + "</td><td>" + escaped(f.kind) + "</td><td>" +
           escaped(f.detail) + "</td><td class=\"num\">" + std::to_string(f.bytes) +
           "</td><td class=\"hash\">" + escaped(f.sha256) + "</td></tr>\n";
  }
  out += "</tbody>\n</table></div>\n";
  out += "<p>Produced by boram " + escaped(page.version) +
         "; check a file with <code>sha256sum FILE</code>.</p>\n</section>\n";

  if (!page.missing.empty()) {
    out += "<section id=\"missing\">\n<h2>Not in this report</h2>\n<ul class=\"missing\">\n";
    for (const std::string& m : page.missing) out += "<li>" + escaped(m) + "</li>\n";
    out += "</ul>\n</section>\n";
  }
  out += "</body>\n</html>\n";
  return out;
}

Section parameters_section(const ParamSet& params) {
  Section s;
  s.id = "parameters";
  s.title = "Robot parameters";
  s.paragraphs.push_back("The parameter files " + params.files() +
                         ", layered in order (a later file overrides an earlier one). "
                         "± is one standard deviation where the files record one.");
  Table t;
  t.caption = "Values";
  t.header = {"key", "value", "± 1σ", "unit", "from"};
  t.numeric = {false, true, true, false, false};
  // How each fit was made ([provenance.*]): a table of its own, after the
  // values, so that they do not crowd them.
  Table prov;
  prov.caption = "How the fitted values were made ([provenance])";
  prov.header = {"key", "value", "from"};
  prov.numeric = {false, false, false};
  for (const ParamEntry& e : params.entries()) {
    if (e.key.size() > 7 && e.key.compare(e.key.size() - 7, 7, "_stddev") == 0) continue;
    const bool provenance = e.key.rfind("provenance.", 0) == 0;
    std::string value;
    if (const double* d = std::get_if<double>(&e.value)) {
      value = num(*d);
    } else if (const std::string* str = std::get_if<std::string>(&e.value)) {
      value = *str;
    } else if (const bool* b = std::get_if<bool>(&e.value)) {
      value = *b ? "true" : "false";
    } else if (const auto* v = std::get_if<std::vector<double>>(&e.value)) {
      for (double x : *v) value += (value.empty() ? "" : ", ") + num(x);
      value = "[" + value + "]";
    }
    if (provenance) {
      prov.rows.push_back({e.key.substr(11), value, fmt::format("{}:{}", e.file, e.line)});
      continue;
    }
    std::string sigma;
    if (auto sd = params.optional_number(e.key + "_stddev")) sigma = num(*sd);
    t.rows.push_back(
        {e.key, value, sigma, unit_of_key(e.key), fmt::format("{}:{}", e.file, e.line)});
  }
  s.tables.push_back(t);
  if (!prov.rows.empty()) s.tables.push_back(prov);
  return s;
}

namespace {

std::string file_name_of(const std::string& path) {
  return path.substr(path.find_last_of('/') + 1);
}

// How a value of the parameter files was measured: the fit whose
// [provenance.*] table is in the value's own file (with the log it names),
// else given in that file.
std::string how_measured(const ParamSet& params, const ParamEntry& e,
                         const std::vector<std::pair<const char*, const char*>>& fits) {
  for (const auto& [table, what] : fits) {
    const std::string prefix = std::string("provenance.") + table + ".";
    for (const ParamEntry& p : params.entries()) {
      if (p.key.rfind(prefix, 0) != 0 || p.file != e.file) continue;
      std::string how = what;
      if (auto log = params.optional_string(prefix + "log")) how += " of " + file_name_of(*log);
      return how;
    }
  }
  return fmt::format("given ({}:{})", file_name_of(e.file), e.line);
}

}  // namespace

Section glance_section(const ParamSet& params, const BalanceDesign& design,
                       const ClosedLoopResult& sim, const std::string& simulation_svg,
                       const std::string& validation_svg, const Envelope* envelope) {
  Section s;
  s.id = "glance";
  s.title = "At a glance";
  s.paragraphs.push_back(
      "The values the gains are designed from; every value follows below, the full parameter "
      "table last.");
  Table t;
  t.caption = "The identified values that matter";
  t.header = {"quantity", "value", "± 1σ", "unit", "how measured"};
  t.numeric = {false, true, true, false, false};
  struct Row {
    const char* key;
    const char* name;
    std::vector<std::pair<const char*, const char*>> fits;
  };
  const std::vector<Row> rows = {
      {"motor.inertia_kgm2",
       "J (motor and wheel inertia)",
       {{"joint", "fit joint"}, {"drop_weight", "drop-weight fit"}}},
      {"motor.friction_torque_Nm",
       "τ_f (Coulomb friction)",
       {{"joint", "fit joint"}, {"drop_weight", "drop-weight fit"}}},
      {"motor.torque_constant_Nm_per_A",
       "K (torque constant)",
       {{"back_emf", "back-emf fit"},
        {"motor", "fit motor (torque-speed runs)"},
        {"torque_speed", "torque-speed fit"}}},
      {"motor.resistance_ohm",
       "R (winding resistance)",
       {{"motor", "fit motor (torque-speed runs)"}, {"torque_speed", "torque-speed fit"}}},
      {"body.inertia_kgm2", "I (body about its centre of gravity)", {{"swing", "swing fit"}}},
      {"body.cg_distance_m", "l (axle to centre of gravity)", {{"swing", "swing fit"}}},
  };
  for (const Row& r : rows) {
    const ParamEntry* e = params.find(r.key);
    if (!e) {
      t.rows.push_back({r.name, "not in the files", "", unit_of_key(r.key), ""});
      continue;
    }
    const double* v = std::get_if<double>(&e->value);
    std::string sigma;
    if (auto sd = params.optional_number(std::string(r.key) + "_stddev")) sigma = num(*sd);
    t.rows.push_back({r.name, v ? num(*v) : std::string("?"), sigma, unit_of_key(r.key),
                      how_measured(params, *e, r.fits)});
  }
  s.tables.push_back(t);
  if (!validation_svg.empty()) {
    s.figures.push_back({validation_svg,
                         "Validation: the measured wheel speed against the model's open-loop "
                         "prediction, and the residual (the section \"Validation\" below)."});
  }
  std::string balance =
      sim.stayed_up
          ? fmt::format("stays up through the scenario, max |θ| {} rad", num(sim.max_abs_theta_rad))
          : fmt::format("FALLS at t = {} s in the scenario", num(sim.fall_time_s));
  if (envelope && envelope->stands_still) {
    balance += fmt::format(
        "; its envelope, each alone from standing still: a tilt knock of {} rad, a "
        "centre-of-gravity shift of {} rad, a push of {} rad/s",
        num(envelope->tilt_rad.largest_survived), num(envelope->cg_shift_rad.largest_survived),
        num(envelope->push_rad_s.largest_survived));
  }
  s.figures.push_back({simulation_svg, "Balancing: the simulated robot " + balance + "."});
  const LoopMargins& m = design.margins;
  Table margins;
  margins.caption = "Margins of the balancing loop (broken at the plant input)";
  margins.header = {"margin", "value", "unit"};
  margins.numeric = {false, true, false};
  margins.rows.push_back(
      {"gain margins (stable for a gain factor between)",
       fmt::format("{} to {}", num(m.gain_margin_lower), num(m.gain_margin_upper)), ""});
  margins.rows.push_back({"phase margin", num(m.phase_margin_deg), "°"});
  margins.rows.push_back({"delay margin", num(1e3 * m.delay_margin_s), "ms"});
  s.tables.push_back(margins);
  return s;
}

Section gains_section(const BalanceDesign& d, const std::string& sources,
                      const std::string& figure_svg) {
  Section s;
  s.id = "gains";
  s.title = "Balancing controller (boram gains)";
  s.paragraphs.push_back(fmt::format(
      "Linearised model of the BoRam paper's eqs. 18-20 from {}, zero-order hold at Ts = {} s, "
      "discrete LQR with Q = diag({}, {}, {}, {}) and R = {}, control law v = -K x + Nbar x_ref "
      "with the state x = [x, θ, ẋ, θ̇].",
      sources, num(d.ts_s), num(d.weights.q(0)), num(d.weights.q(1)), num(d.weights.q(2)),
      num(d.weights.q(3)), num(d.weights.r)));
  s.paragraphs.push_back(fmt::format(
      "Controllability matrix of (Ad, Bd): rank {} of 4, condition number {}. The Riccati "
      "equation was solved in {} doubling steps, relative residual {}.",
      d.controllability.rank, num(d.controllability.condition_number), d.dare_iterations,
      num(d.dare_relative_residual)));
  Table gains;
  gains.caption = "Gains";
  gains.header = {"gain", "value", "unit"};
  gains.numeric = {false, true, false};
  gains.rows = {{"K_x", num(d.K(0)), "V/m"},
                {"K_theta", num(d.K(1)), "V/rad"},
                {"K_x_dot", num(d.K(2)), "V·s/m"},
                {"K_theta_dot", num(d.K(3)), "V·s/rad"},
                {"Nbar", num(d.Nbar), "V/m"}};
  s.tables.push_back(gains);
  Table poles;
  poles.caption = "Poles (z-plane, and as continuous poles s = ln(z)/Ts)";
  poles.header = {
      "loop", "z", "|z|", "damping ratio", "natural frequency [rad/s]", "time constant [s]"};
  poles.numeric = {false, true, true, true, true, true};
  // In words where a number would be infinite: a pole at z = 0 (deadbeat),
  // on the unit circle (an integrator: it neither grows nor decays) or
  // outside it (it grows, by e every 1 / Re(s) seconds).
  auto add = [&](const char* loop, const std::vector<std::complex<double>>& set) {
    for (const auto& z : set) {
      const PoleInfo p = describe_discrete_pole(z, d.ts_s);
      std::string damping = fmt::format("{:.3f}", p.damping_ratio);
      std::string frequency = num(p.natural_freq_rad_s);
      std::string tau = num(p.time_constant_s);
      if (p.magnitude == 0) {
        frequency = "none (deadbeat)";
      } else if (std::abs(p.magnitude - 1) < 1e-12) {
        damping += " (on the unit circle)";
        tau = "none: it neither grows nor decays";
      } else if (p.magnitude > 1) {
        damping += " (unstable)";
        tau = fmt::format("none: it grows by e every {} s", num(d.ts_s / std::log(p.magnitude)));
      }
      poles.rows.push_back({loop, fmt::format("{:.6f} {:+.6f}i", z.real(), z.imag()),
                            fmt::format("{:.5f}", p.magnitude), damping, frequency, tau});
    }
  };
  add("closed", d.closed_loop_poles);
  add("open", d.open_loop_poles);
  s.tables.push_back(poles);
  if (!figure_svg.empty()) {
    s.figures.push_back({figure_svg,
                         "Closed-loop poles (eigenvalues of Ad - Bd K, circles) inside the unit "
                         "circle, with the open-loop poles (eigenvalues of Ad, crosses); right: "
                         "close-up of the region they occupy."});
  }
  return s;
}

namespace {
std::string pm(double v, double sd) { return fmt::format("{:.6g} ± {:.2g}", v, sd); }
}  // namespace

Section drop_weight_section(const DropWeightFit& f, const std::string& log,
                            const std::string& wheel, const std::string& figure_svg) {
  Section s;
  s.id = "drop-weight-" + std::to_string(std::hash<std::string>{}(log) % 100000);
  s.title = "Drop-weight fit: " + log.substr(log.find_last_of('/') + 1);
  s.paragraphs.push_back(fmt::format(
      "boram fit drop-weight on {} ({} wheel): the encoder angle of the whole run fitted with the "
      "piecewise model of eqs. 23-25 (rest, accelerating, coasting, stopped); Ceres converged in "
      "{} iterations; residual RMS {:.4g} rad = {:.3f} counts (quantisation alone 0.289).",
      log, wheel, f.iterations, f.rmse_rad, f.rmse_rad / f.quantum_rad));
  Table t;
  t.caption = "Identified values (± one standard deviation)";
  t.header = {"quantity", "value ± 1σ", "unit"};
  t.numeric = {false, true, false};
  t.rows = {
      {"J (inertia of the actuator assembly)", pm(f.inertia_kgm2, f.inertia_kgm2_stddev), "kg·m²"},
      {"τf (Coulomb friction)", pm(f.friction_torque_Nm, f.friction_torque_Nm_stddev), "N·m"},
      {"a1 (accelerating)", pm(f.accel_rad_s2, f.accel_rad_s2_stddev), "rad/s²"},
      {"a2 (coasting)", pm(f.decel_rad_s2, f.decel_rad_s2_stddev), "rad/s²"},
      {"τg (string torque)", pm(f.tau_g_Nm, f.tau_g_Nm_stddev), "N·m"},
      {"release time", pm(f.release_time_s, f.release_time_s_stddev), "s"},
      {"detach time", pm(f.detach_time_s, f.detach_time_s_stddev), "s"}};
  s.tables.push_back(t);
  for (const std::string& w : f.warnings) s.paragraphs.push_back("warning: " + w);
  if (!figure_svg.empty()) {
    s.figures.push_back({figure_svg,
                         "Encoder angle and rate against time with the fitted model, release, "
                         "detach and stop marked; residuals in encoder counts."});
  }
  return s;
}

Section cross_checks_section(const std::vector<CrossCheck>& checks) {
  Section s;
  s.id = "cross-checks";
  s.title = "Cross-checks between runs";
  std::size_t disagreeing = 0;
  for (const CrossCheck& c : checks) disagreeing += c.agrees ? 0 : 1;
  s.paragraphs.push_back(fmt::format(
      "Quantities that more than one run measured, side by side; a pair disagrees when it is "
      "more than {:g} standard deviations of its difference apart. {} of {} disagree.",
      kCrossCheckSigmas, disagreeing, checks.size()));
  Table t;
  t.caption = "Each check (± one standard deviation)";
  t.header = {"quantity",   "first run", "value ± 1σ", "second run",
              "value ± 1σ", "apart [σ]", "verdict"};
  t.numeric = {false, false, true, false, true, true, false};
  for (const CrossCheck& c : checks) {
    t.rows.push_back({c.quantity + " [" + c.unit + "]", c.first_run, pm(c.first, c.first_stddev),
                      c.second_run, pm(c.second, c.second_stddev),
                      fmt::format("{:.1f}", c.difference_sigmas), c.agrees ? "agree" : "disagree"});
  }
  s.tables.push_back(t);
  for (const CrossCheck& c : checks)
    s.paragraphs.push_back((c.agrees ? "" : "warning: ") + c.message);
  return s;
}

Section back_emf_section(const BackEmfFit& f, const std::string& log, const std::string& wheel,
                         double divider_gain, double adc_reference_V) {
  Section s;
  s.id = "back-emf-" + std::to_string(std::hash<std::string>{}(log) % 100000);
  s.title = "Back-emf K: " + log.substr(log.find_last_of('/') + 1);
  s.paragraphs.push_back(fmt::format(
      "boram fit back-emf on {} ({} wheel, divider gain {}, ADC reference {} V): the integral of "
      "the motor's back-emf on A5 against the encoder angle; {} rows, residual RMS {:.3g} V·s, "
      "peak emf {:.3g} V. It is a measurement of K independent of the torque-speed fits "
      "(docs/drop-weight.md), a prior for boram fit motor (--measured-K-Nm-per-A).",
      log, wheel, divider_gain, adc_reference_V, f.samples, f.rmse_V_s, f.peak_emf_V));
  Table t;
  t.caption = "Measured value (± one standard deviation)";
  t.header = {"quantity", "value ± 1σ", "unit"};
  t.numeric = {false, true, false};
  t.rows = {{"K (torque constant, = Ke)", pm(f.K_Nm_per_A, f.K_Nm_per_A_stddev), "N·m/A"},
            {"A5 at zero emf", num(f.a5_zero_emf_V), "V"}};
  s.tables.push_back(t);
  for (const std::string& w : f.warnings) s.paragraphs.push_back("warning: " + w);
  return s;
}

Section swing_section(const SwingFit& f, const SwingPeriodEstimate& period,
                      const SwingEffect* effect, const std::string& figure_svg) {
  Section s;
  s.id = "swing";
  s.title = "Swing test: body inertia and centre of gravity";
  s.paragraphs.push_back(fmt::format(
      "boram fit swing on {} run{}: the body hanging below its held axle, the wheels clamped, "
      "fitted as the nonlinear pendulum (I + M l² + J_d) θ̈ = M g l sin θ − friction over every "
      "sample of both encoders and the gyro; {}. Ceres converged in {} iterations; χ² per "
      "degree of freedom {:.3f}, residual lag-1 autocorrelation {:.2f} (the covariance is "
      "inflated for it).",
      f.runs.size(), f.runs.size() == 1 ? "" : "s",
      f.cg_identified ? "two set-ups (a known added mass) give I and l together"
                      : "one set-up: l is the parameter files'",
      f.iterations, f.chi2_per_dof, f.residual_lag1_autocorrelation));
  Table t;
  t.caption = "Identified values (± one standard deviation)";
  t.header = {"quantity", "value ± 1σ", "unit"};
  t.numeric = {false, true, false};
  t.rows = {
      {"I (body, about its centre of gravity)", pm(f.inertia_kgm2, f.inertia_kgm2_stddev), "kg·m²"},
      {f.cg_identified ? "l (axle to centre of gravity)" : "l (given)",
       pm(f.cg_distance_m, f.cg_distance_m_stddev), "m"},
      {"I + M l² (body, about the axle)", pm(f.axle_inertia_kgm2, f.axle_inertia_kgm2_stddev),
       "kg·m²"},
      {"pendulum inertia, the drives included",
       pm(f.swing_inertia_kgm2, f.swing_inertia_kgm2_stddev), "kg·m²"},
      {"Coulomb friction, both drives", pm(f.friction_torque_Nm, f.friction_torque_Nm_stddev),
       "N·m"}};
  if (f.viscous) {
    t.rows.push_back({"viscous friction",
                      pm(f.viscous_friction_Nm_s_per_rad, f.viscous_friction_Nm_s_per_rad_stddev),
                      "N·m·s/rad"});
  }
  t.rows.push_back(
      {"the stopwatch method's I (small-angle period)", num(period.inertia_kgm2), "kg·m²"});
  t.rows.push_back(
      {"the stopwatch method's l", f.cg_identified ? num(period.cg_distance_m) : "—", "m"});
  s.tables.push_back(t);
  Table runs;
  runs.caption = "Each run";
  runs.header = {"log",
                 "added mass [kg]",
                 "at [m]",
                 "held at [rad]",
                 "fitted from [s]",
                 "to [s]",
                 "encoder residual [counts RMS]",
                 "gyro residual [rad/s RMS]"};
  runs.numeric = {false, true, true, true, true, true, true, true};
  for (const SwingRunFit& r : f.runs) {
    runs.rows.push_back({r.name, num(r.added_mass_kg), num(r.added_mass_distance_m),
                         fmt::format("{:.3f}", r.deflection_rad), fmt::format("{:.3f}", r.start_s),
                         fmt::format("{:.3f}", r.end_s),
                         fmt::format("{:.3f}", r.enc_rms_rad / r.encoder_quantum_rad),
                         fmt::format("{:.3g}", r.gyro_rms_rad_s)});
  }
  s.tables.push_back(runs);
  if (effect) {
    Table e;
    e.caption =
        "What it changes: the LQR and its margins from the parameter files' I and l "
        "and from the swing's";
    e.header = {
        "from", "I [kg·m²]", "l [m]", "K", "gain margins", "phase margin [°]", "delay margin [ms]"};
    e.numeric = {false, true, true, true, true, true, true};
    auto row = [](const char* from, const RobotParams& p, const BalanceDesign& d) {
      return std::vector<std::string>{
          from,
          num(p.body_inertia_kgm2),
          num(p.body_cg_distance_m),
          fmt::format("{:.4g}, {:.4g}, {:.4g}, {:.4g}", d.K(0), d.K(1), d.K(2), d.K(3)),
          fmt::format("{:.3f} to {:.3f}", d.margins.gain_margin_lower, d.margins.gain_margin_upper),
          fmt::format("{:.1f}", d.margins.phase_margin_deg),
          fmt::format("{:.1f}", 1e3 * d.margins.delay_margin_s)};
    };
    e.rows = {row("the parameter files", effect->files, effect->before),
              row("the swing", effect->measured, effect->after)};
    if (effect->files_gains_on_measured) {
      const LoopMargins& m = *effect->files_gains_on_measured;
      e.rows.push_back({"the files' gains on the swing's body",
                        num(effect->measured.body_inertia_kgm2),
                        num(effect->measured.body_cg_distance_m), "as the files'",
                        fmt::format("{:.3f} to {:.3f}", m.gain_margin_lower, m.gain_margin_upper),
                        fmt::format("{:.1f}", m.phase_margin_deg),
                        fmt::format("{:.1f}", 1e3 * m.delay_margin_s)});
    } else {
      e.rows.push_back(
          {"the files' gains on the swing's body", num(effect->measured.body_inertia_kgm2),
           num(effect->measured.body_cg_distance_m), "as the files'", "not stable", "—", "—"});
    }
    s.tables.push_back(e);
  }
  for (const std::string& w : f.warnings) s.paragraphs.push_back("warning: " + w);
  if (!figure_svg.empty()) {
    s.figures.push_back({figure_svg,
                         "Each run's body angle from hanging straight down, measured by the "
                         "encoders and as the fitted pendulum swings it; the residual in counts."});
  }
  return s;
}

Section torque_speed_section(const std::vector<TorqueSpeedCurve>& curves, std::size_t reference,
                             const Mechanics& m, const std::string& mechanics_from,
                             const std::vector<PwmSpread>& spreads,
                             const PwmRecommendation& recommendation,
                             const std::vector<Figure>& figures) {
  Section s;
  s.id = "torque-speed";
  s.title = "Torque-speed fit (K, R) and PWM comparison";
  s.paragraphs.push_back(fmt::format(
      "boram fit torque-speed: each constant-duty step's spin-up fitted with the closed-form "
      "solution of eq. 26, J = {} kg·m² and τf = {} N·m {}.",
      num(m.inertia_kgm2), num(m.friction_torque_Nm), mechanics_from));
  if (reference < curves.size()) {
    const TorqueSpeedCurve& r = curves[reference];
    s.paragraphs.push_back(fmt::format(
        "Reference curve (the smallest |slope|, the paper's choice): duty {:.3f} at {:g} Hz: "
        "K = {} N·m/A, R = {} Ω.",
        r.duty, r.pwm_hz, pm(r.K_Nm_per_A, r.K_Nm_per_A_stddev), pm(r.R_ohm, r.R_ohm_stddev)));
  }
  Table t;
  t.caption = "Curves (± one standard deviation)";
  t.header = {"log",       "PWM [Hz]", "duty",     "v [V]", "slope [N·m·s/rad]", "intercept [N·m]",
              "K [N·m/A]", "R [Ω]",    "RMS [rad]"};
  t.numeric = {false, true, true, true, true, true, true, true, true};
  for (std::size_t i = 0; i < curves.size(); ++i) {
    const TorqueSpeedCurve& c = curves[i];
    t.rows.push_back({c.source + (i == reference ? " (reference)" : ""),
                      fmt::format("{:g}", c.pwm_hz), fmt::format("{:.3f}", c.duty),
                      num(c.voltage_V), pm(c.slope_Nm_s_per_rad, c.slope_Nm_s_per_rad_stddev),
                      pm(c.intercept_Nm, c.intercept_Nm_stddev),
                      pm(c.K_Nm_per_A, c.K_Nm_per_A_stddev), pm(c.R_ohm, c.R_ohm_stddev),
                      fmt::format("{:.3g}", c.rmse_rad)});
  }
  s.tables.push_back(t);
  if (!spreads.empty()) {
    const bool by_fit = recommendation.recommended_by == "validated_fit";
    s.paragraphs.push_back(
        by_fit ? "PWM comparison, as boram compare-pwm makes it: the frequency whose "
                 "motor-and-drive model predicts its held-out data best is recommended (the "
                 "validated fit: the model fitted on part of the data, simulated open loop over "
                 "the rest, wheel speeds compared)."
               : "PWM comparison, as boram compare-pwm makes it: recommended by the smallest "
                 "slope spread, as the motor model could not be cross-validated at every "
                 "frequency.");
    for (const std::string& w : recommendation.warnings) s.paragraphs.push_back("warning: " + w);
    Table p;
    p.caption = by_fit ? "Slope spread and validated fit per PWM frequency (best fit recommended)"
                       : "Slope spread and validated fit per PWM frequency (smallest spread "
                         "recommended)";
    p.header = {"PWM [Hz]", "curves", "slope spread", "validated fit [%]", "validation", ""};
    p.numeric = {true, true, true, true, false, false};
    for (const PwmSpread& x : spreads) {
      p.rows.push_back({fmt::format("{:g}", x.pwm_hz), std::to_string(x.curves),
                        std::isfinite(x.slope_spread) ? fmt::format("{:.4g}", x.slope_spread) : "-",
                        std::isfinite(x.validated_fit_percent)
                            ? fmt::format("{:.2f}", x.validated_fit_percent)
                            : "-",
                        x.validation_method.empty() ? "not cross-validated: " + x.validation_refused
                                                    : x.validation_method,
                        x.recommended ? "recommended" : ""});
    }
    s.tables.push_back(p);
  }
  s.figures = figures;
  return s;
}

Section torque_speed_section(const std::vector<TorqueSpeedCurve>& curves, std::size_t reference,
                             const Mechanics& m, const std::string& mechanics_from,
                             const std::vector<PwmSpread>& spreads,
                             const std::vector<Figure>& figures) {
  return torque_speed_section(curves, reference, m, mechanics_from, spreads,
                              PwmRecommendation{"slope_spread", {}}, figures);
}

namespace {
const FittedValue* fitted(const StructureFit& f, const std::string& name) {
  for (const FittedValue& v : f.values) {
    if (v.name == name) return &v;
  }
  return nullptr;
}
}  // namespace

Section motor_model_section(const MotorModelFit& fit, const WheelMechanics& mech,
                            const std::string& logs, const std::string& mechanics_from,
                            const std::vector<std::string>& warnings) {
  Section s;
  s.id = "motor-model";
  s.title = "Motor and drive (boram fit motor)";
  const StructureFit& best = fit.candidates[fit.chosen];
  s.paragraphs.push_back(fmt::format(
      "boram fit motor on {}: K and R fitted together with the L293D drive (driver drop, clamp "
      "diodes, decay path, the motor's inductance) over every row, by simulating the wheel under "
      "the recorded duties; J = {} kg·m², τf = {} N·m, b = {} N·m·s/rad {}. The drive structure "
      "is chosen by the smallest BIC: {}.",
      logs, num(mech.inertia_kgm2), num(mech.friction_torque_Nm),
      num(mech.viscous_friction_Nm_s_per_rad), mechanics_from, label(best)));
  Table c;
  c.caption = "Drive structures compared (output error in encoder counts)";
  c.header = {"structure", "parameters", "RMS [counts]", "BIC", "AIC", "K [N·m/A]", "R [Ω]", ""};
  c.numeric = {false, true, true, true, true, true, true, false};
  for (std::size_t i = 0; i < fit.candidates.size(); ++i) {
    const StructureFit& f = fit.candidates[i];
    if (!f.converged) {
      c.rows.push_back({label(f), f.values.empty() ? "-" : std::to_string(f.values.size()), "-",
                        "-", "-", "-", "-", f.message});
      continue;
    }
    const FittedValue* K = fitted(f, "K_Nm_per_A");
    const FittedValue* R = fitted(f, "R_ohm");
    c.rows.push_back({label(f), std::to_string(f.values.size()),
                      fmt::format("{:.3f}", f.rmse_counts), fmt::format("{:.1f}", f.bic),
                      fmt::format("{:.1f}", f.aic), K ? num(K->value) : "-",
                      R ? num(R->value) : "-", i == fit.chosen ? "chosen (smallest BIC)" : ""});
  }
  s.tables.push_back(c);
  Table v;
  v.caption = "The chosen model (± one standard deviation)";
  v.header = {"quantity", "value ± 1σ", "unit"};
  v.numeric = {false, true, false};
  const struct {
    const char* name;
    const char* label;
    const char* unit;
  } rows[] = {{"K_Nm_per_A", "K (torque constant)", "N·m/A"},
              {"R_ohm", "R (armature resistance)", "Ω"},
              {"driver_drop_V", "driver drop (source + sink)", "V"},
              {"diode_drop_V", "clamp diode drop", "V"},
              {"inductance_H", "inductance L", "H"},
              {"driver_drop_asymmetry_V", "driver drop, forward − backward", "V"},
              {"brake_drop_V", "brake dead zone (sink + diode)", "V"}};
  const Identifiability& id = fit.identifiability;
  for (const auto& r : rows) {
    const std::string name = r.name;
    if (id.K_and_R_undetermined && (name == "K_Nm_per_A" || name == "R_ohm")) {
      // Not a sigma: the runs fix only the equivalent motor (the drive's
      // scaling symmetry); the interval comes from the structure.
      const double* span = name == "K_Nm_per_A" ? id.K_interval_Nm_per_A : id.R_interval_ohm;
      v.rows.push_back({std::string(r.label) + ", not determined by these runs",
                        fmt::format("{} to {}", num(span[0]), num(span[1])), r.unit});
      continue;
    }
    if (const FittedValue* x = fitted(best, r.name)) {
      v.rows.push_back(
          {std::string(r.label) +
               (best.per_direction && std::string(r.name) == "driver_drop_V"
                    ? ", mean of both directions"
                    : "") +
               (best.drop_held && std::string(r.name) == "driver_drop_V" ? " (held at 0)" : ""),
           best.drop_held ? num(x->value) + " (the equivalent drop-free motor's)"
                          : pm(x->value, x->stddev),
           r.unit});
    }
  }
  v.rows.push_back({"torque per volt (stall, forward)",
                    pm(id.torque_per_volt_Nm_per_V, id.torque_per_volt_Nm_per_V_stddev), "N·m/V"});
  v.rows.push_back(
      {"torque per volt (stall, backward)",
       pm(id.torque_per_volt_backward_Nm_per_V, id.torque_per_volt_backward_Nm_per_V_stddev),
       "N·m/V"});
  v.rows.push_back({"back-emf damping K²/R",
                    pm(id.damping_Nm_s_per_rad, id.damping_Nm_s_per_rad_stddev), "N·m·s/rad"});
  if (fit.dead_band_duty.size() == 2) {
    v.rows.push_back(
        {"dead band, forward (duty)", fmt::format("{:.4f}", fit.dead_band_duty[0]), ""});
    v.rows.push_back(
        {"dead band, backward (duty)", fmt::format("{:.4f}", fit.dead_band_duty[1]), ""});
  }
  v.rows.push_back({"K–R correlation", fmt::format("{:.4f}", id.K_R_correlation), ""});
  v.rows.push_back({"condition number", num(id.condition_number), ""});
  s.tables.push_back(v);
  s.paragraphs.push_back("What the data determine: " + id.explanation);
  for (const std::string& w : warnings) s.paragraphs.push_back("warning: " + w);
  return s;
}

Section validation_section(const std::string& model_files, const std::string& drive,
                           int half_window, const std::vector<ValidationRow>& rows,
                           const SpeedComparison& pooled, const std::string& figure_svg) {
  Section s;
  s.id = "validation";
  s.title = "Validation (boram validate)";
  s.paragraphs.push_back(fmt::format(
      "The model of {} (drive: {}) simulated open loop from each log's first row under its "
      "recorded duties, and compared with the encoder: fit = 100 (1 − |w − ŵ| / |w − mean(w)|) "
      "on wheel speed, both speeds by a centred difference over ±{} rows; the residual is white "
      "when every autocorrelation at lags 1-25 lies within the 99 % bound.",
      model_files, drive, half_window));
  Table t;
  t.caption = "Fit of wheel speed";
  t.header = {"log", "wheel", "fit [%]", "RMSE [rad/s]", "max |r_k|", "99 % bound", "white"};
  t.numeric = {false, false, true, true, true, true, false};
  auto add = [&](const std::string& log, const std::string& wheel, const SpeedComparison& c) {
    t.rows.push_back({log, wheel, fmt::format("{:.2f}", c.fit_percent), num(c.rmse_rad_s),
                      fmt::format("{:.3f}", c.autocorrelation_max),
                      fmt::format("{:.3f}", c.bound_99), c.white ? "yes" : "no"});
  };
  for (const ValidationRow& r : rows) add(r.log, r.wheel, r.comparison);
  if (rows.size() > 1) add("all (pooled)", "", pooled);
  s.tables.push_back(t);
  if (!figure_svg.empty()) {
    s.figures.push_back({figure_svg,
                         "Measured and predicted wheel speed against time, and the residual "
                         "(measured − predicted)."});
  }
  return s;
}

Section simulation_section(const ClosedLoopResult& r, const std::string& figure_svg) {
  Section s;
  s.id = "simulation";
  s.title = "Closed-loop simulation (boram simulate)";
  s.paragraphs.push_back(
      "The nonlinear robot under the designed LQR through the paper's section 10 scenario (a "
      "0.2 m wheel-position step at 1 s, 0.1 rad/s body-rate pulses 0.2 s wide every 2 s, a "
      "0.1 rad body-angle step).");
  Table t;
  t.caption = "Verdict";
  t.header = {"quantity", "value", "unit"};
  t.numeric = {false, true, false};
  // In words where there is no number: never settled, or fell.
  const bool settled = std::isfinite(r.settling_time_s);
  const bool ended = std::isfinite(r.final_x_error_m);
  t.rows = {{"stayed up", r.stayed_up ? "yes" : "no", ""},
            {"max |θ|", num(r.max_abs_theta_rad), "rad"},
            {"settling time (2 %, without disturbances)",
             settled ? num(r.settling_time_s) : "never within 2 %", settled ? "s" : ""},
            {"final x error", ended ? num(r.final_x_error_m) : "none: it fell", ended ? "m" : ""},
            {"samples in saturation", fmt::format("{:.2f}", 100 * r.saturation_fraction), "%"},
            {"max |v| asked", num(r.max_abs_voltage_V), "V"},
            {"voltage limit", num(r.voltage_limit_V), "V"},
            {"duration", num(r.duration_s), "s"}};
  if (!r.stayed_up) t.rows.push_back({"fell at", num(r.fall_time_s), "s"});
  s.tables.push_back(t);
  if (!figure_svg.empty()) {
    s.figures.push_back({figure_svg,
                         "Wheel position with its reference, body angle and motor voltage against "
                         "time (the paper's Figure 25); the voltage limit dotted, saturation "
                         "shaded."});
  }
  return s;
}

Section robustness_section(const RobustnessResult& r, std::uint64_t seed) {
  Section s;
  s.id = "robustness";
  s.title = "Robustness (boram simulate --robustness)";
  const std::size_t n = r.samples.size();
  const RobustnessSample& w = r.samples[r.worst];
  s.paragraphs.push_back(fmt::format(
      "{} plants drawn around the files' values (each from its normal distribution with the "
      "file's standard deviation{}, seed {}), each under the same gains through the same "
      "scenario: {} of them stayed up ({:.1f} %). The worst {}.",
      n,
      r.K_R_correlation != 0
          ? fmt::format("; K and R with their fit's correlation {:.3f}", r.K_R_correlation)
          : std::string(),
      seed, r.stayed_up, 100.0 * static_cast<double>(r.stayed_up) / static_cast<double>(n),
      w.stayed_up ? fmt::format("leaned to {} rad", num(w.max_abs_theta_rad))
                  : fmt::format("fell at {} s", num(w.fall_time_s))));
  Table t;
  t.caption = "The values drawn, and the worst sample's";
  t.header = {"value", "file's", "standard deviation", "worst sample", "in standard deviations"};
  t.numeric = {false, true, true, true, true};
  for (std::size_t i = 0; i < r.values.size(); ++i) {
    const UncertainValue& v = r.values[i];
    t.rows.push_back({v.key, num(v.nominal), num(v.stddev), num(w.values[i]),
                      fmt::format("{:+.2f}", (w.values[i] - v.nominal) / v.stddev)});
  }
  s.tables.push_back(t);
  return s;
}

Section feasibility_section(const FeasibilityResult& r, const TrackingResult* tracked,
                            const PhysicalLimit* cg_limit, double stall_cg_limit_rad,
                            const Envelope* envelope, const std::string& plant,
                            const std::string& culprit, const std::string& reason) {
  Section s;
  s.id = "feasibility";
  s.title = "Feasibility: which failed (boram simulate --feasibility)";
  s.paragraphs.push_back(fmt::format(
      "A trajectory-optimisation oracle (Ceres, multiple shooting, docs/feasibility.md) on {}: "
      "is there any input within the drive's limit [-{}, {}] V, held for {} s at a time, that "
      "keeps the robot up from the scenario's theta step at {} s for {} s and brings it to rest "
      "leaning back to θ = {} rad? Answer: {}. {}",
      plant, num(r.max_backward_V), num(r.max_forward_V), num(r.interval_s), num(r.start_s),
      num(r.horizon_s), num(r.terminal_theta_target_rad), to_string(r.status), r.reason));
  Table t;
  t.caption = "The oracle";
  t.header = {"quantity", "value", "unit"};
  t.numeric = {false, true, false};
  t.rows.push_back({"status", to_string(r.status), ""});
  t.rows.push_back({"largest defect (the trajectory against the dynamics)", num(r.max_defect),
                    "m, rad, m/s, rad/s"});
  t.rows.push_back({"terminal residual", num(r.terminal_error), "rad, m/s, rad/s, V"});
  t.rows.push_back({"peak |θ|", num(r.max_abs_theta_rad), "rad"});
  t.rows.push_back({"peak |ẋ|", num(r.max_abs_x_dot_m_s), "m/s"});
  t.rows.push_back({"peak |u|", num(r.max_abs_voltage_V), "V"});
  t.rows.push_back({"iterations (starts)", fmt::format("{} ({})", r.iterations, r.starts), ""});
  t.rows.push_back({"solve time", num(r.solve_time_s), "s"});
  if (tracked) {
    t.rows.push_back({"followed on the plant with LQR feedback",
                      tracked->stayed_up
                          ? (tracked->settled ? "stays up, settles" : "stays up, not settled")
                          : "falls",
                      ""});
  }
  if (cg_limit) {
    t.rows.push_back(
        {"physical limit: the largest CG shift a bounded input was shown to survive "
         "(a lower bound; none found just above)",
         "at least " + num(cg_limit->largest_feasible), "rad"});
  }
  if (envelope && envelope->stands_still) {
    t.rows.push_back({"the LQR's envelope: largest CG shift survived (the design model)",
                      num(envelope->cg_shift_rad.largest_survived), "rad"});
  }
  t.rows.push_back({"closed-form stall bound (necessary only)", num(stall_cg_limit_rad), "rad"});
  s.tables.push_back(t);
  s.paragraphs.push_back(fmt::format("Which failed: {}. {}", culprit, reason));
  return s;
}

Section envelope_section(const Envelope& e, const Scenario& scenario) {
  Section s;
  s.id = "envelope";
  s.title = "Envelope (boram simulate --envelope)";
  if (!e.stands_still) {
    s.paragraphs.push_back("The loop does not stand still undisturbed: it has no envelope.");
    return s;
  }
  s.paragraphs.push_back(fmt::format(
      "The largest single disturbance of each kind that the loop survives within the supply: "
      "each alone, {} s after standing still, no reference step, {} s runs, found to {} % by "
      "doubling and bisection ({} runs). Each bound is one scenario file away "
      "(docs/simulation.md).",
      num(kEnvelopeStart_s), num(kEnvelopeDuration_s), num(100 * e.relative_resolution), e.runs));
  Table t;
  t.caption = "Envelope";
  t.header = {"disturbance", "largest survived", "smallest fallen", "unit"};
  t.numeric = {false, true, true, false};
  auto row = [&t](const std::string& what, const EnvelopeBound& b, const char* unit) {
    t.rows.push_back(
        {what, num(b.largest_survived),
         b.capped ? std::string("none up to the search's cap") : num(b.smallest_fallen), unit});
  };
  row(fmt::format("tilt knock (in {} s)", num(kKnockDuration_s)), e.tilt_rad, "rad");
  row("centre-of-gravity shift", e.cg_shift_rad, "rad");
  row(fmt::format("push ({} s body-rate pulse)", num(kEnvelopePushWidth_s)), e.push_rad_s, "rad/s");
  s.tables.push_back(t);
  // The scenario's own step against the bound of its kind.
  if (scenario.theta_step_rad != 0) {
    const bool cg = scenario.theta_step_kind == ThetaStepKind::kCg;
    const EnvelopeBound& b = cg ? e.cg_shift_rad : e.tilt_rad;
    const double step = std::abs(scenario.theta_step_rad);
    s.paragraphs.push_back(fmt::format(
        "The scenario's {} of {} rad at {} s is {} this envelope's {} rad{}.",
        cg ? "centre-of-gravity shift" : "tilt knock", num(step), num(scenario.theta_step_time_s),
        step > b.largest_survived ? "beyond" : "within", num(b.largest_survived),
        step > b.largest_survived
            ? ": alone, from standing still, this loop falls. In the scenario the step comes "
              "after the reference step and the pulses, which can leave the loop better or "
              "worse placed to take it: the simulation above says which"
            : ""));
  }
  return s;
}

Section firmware_section(const TraceSummary& fw, const ClosedLoopResult& host,
                         const std::string& trace) {
  Section s;
  s.id = "firmware";
  s.title = "The compiled firmware in simavr (boram-simrig)";
  s.paragraphs.push_back(
      "The balancing firmware built from this page's gains header, run in simavr against a "
      "simulated robot through the same scenario (its trace: " +
      trace +
      "), beside the host simulation above. The firmware adds what the host simulation leaves "
      "out: its own Kalman filter on the simulated IMU, the encoder counts, the 8-bit PWM and "
      "its latency.");
  Table t;
  t.caption = "Host simulation and firmware";
  t.header = {"quantity", "host simulation", "firmware in simavr", "unit"};
  t.numeric = {false, true, true, false};
  auto fell = [](bool up, double at) { return up ? std::string("no") : num(at); };
  t.rows = {
      {"stayed up", host.stayed_up ? "yes" : "no", fw.stayed_up ? "yes" : "no", ""},
      {"fell at", fell(host.stayed_up, host.fall_time_s), fell(fw.stayed_up, fw.fall_time_s), "s"},
      {"max |θ| (before a fall)", num(host.max_abs_theta_rad), num(fw.max_abs_theta_rad), "rad"},
      {"duration", num(host.duration_s), num(fw.duration_s), "s"}};
  s.tables.push_back(t);
  return s;
}

InputFile log_input(const std::string& path, const Log& log, const std::string& bytes) {
  InputFile f;
  f.path = path;
  f.kind = "log: " + log.experiment;
  f.bytes = bytes.size();
  std::string detail = fmt::format("{} rows", log.rows());
  if (log.rows() > 1) {
    detail += fmt::format(", {:.3g} s", log.t_s.back() - log.t_s.front());
  }
  detail += fmt::format(", {} counts/rev", log.encoder_cpr);
  for (const char* key : {"pwm_hz", "supply_V", "load_mass_kg", "frames_lost"}) {
    if (auto v = log.meta(key)) detail += fmt::format(", {} = {}", key, *v);
  }
  f.detail = detail;
  return f;
}

}  // namespace boram::report
