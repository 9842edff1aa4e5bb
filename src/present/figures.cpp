#include "present/figures.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <complex>

#include "core/constants.hpp"
#include "core/fitted_curves.hpp"
#include "core/margins.hpp"

namespace boram::figures {
namespace {

using plot::Axis;
using plot::Panel;
using plot::Series;
using plot::Style;
namespace colour = plot::colour;

std::string short_g(double v) { return fmt::format("{:.4g}", v); }

// "26.04 ± 0.012 rad/s²"
std::string plus_minus(double v, double sd, const std::string& unit) {
  return fmt::format("{:.5g} ± {:.2g}{}{}", v, sd, unit.empty() ? "" : " ", unit);
}

std::string base_name(const std::string& path) { return path.substr(path.find_last_of('/') + 1); }

Series line(const std::string& name, std::vector<double> x, std::vector<double> y, const char* col,
            Style style = Style::kLine, double width = 1.6) {
  Series s;
  s.name = name;
  s.x = std::move(x);
  s.y = std::move(y);
  s.style = style;
  s.colour = col;
  s.width = width;
  return s;
}

const char* const kCurveColours[] = {colour::kBlue,   colour::kVermillion, colour::kGreen,
                                     colour::kPurple, colour::kOrange,     colour::kSky,
                                     colour::kBlack,  colour::kGrey};
const char* curve_colour(std::size_t i) { return kCurveColours[i % 8]; }

// A measured rate for the figures: timed at the encoder's count changes over
// at least kRateMinCounts counts and kRatePeriods sample periods, so that it
// is within about 2 % of the rate, without bands one count apart.
constexpr int kRateMinCounts = 3;
constexpr double kRatePeriods = 50;
double rate_interval_s(const std::vector<double>& t) {
  return t.size() > 1 ? kRatePeriods * (t.back() - t.front()) / static_cast<double>(t.size() - 1)
                      : 0.0;
}
TimedRates measured_rate(const std::vector<double>& t, const std::vector<double>& angle_rad,
                         double quantum_rad) {
  return count_timed_rate(t, angle_rad, quantum_rad, kRateMinCounts, rate_interval_s(t));
}

std::string duty_label(const TorqueSpeedCurve& c) {
  return fmt::format("duty {:.1f} %", 100 * c.duty);
}

plot::Series pole_series(const std::string& name, const std::vector<std::complex<double>>& poles,
                         Style style, const char* col) {
  Series s;
  s.name = name;
  s.style = style;
  s.colour = col;
  for (const auto& z : poles) {
    s.x.push_back(z.real());
    s.y.push_back(z.imag());
  }
  return s;
}

// The unit circle |z| = 1, the stability boundary of a discrete system.
plot::Series unit_circle() {
  Series s;
  s.name = "unit circle |z| = 1";
  s.colour = colour::kGrey;
  s.width = 1.2;
  constexpr int kPoints = 721;
  const double pi = std::acos(-1.0);
  for (int i = 0; i < kPoints; ++i) {
    double a = 2 * pi * i / (kPoints - 1);
    s.x.push_back(std::cos(a));
    s.y.push_back(std::sin(a));
  }
  return s;
}

}  // namespace

std::string file_names(const std::vector<std::string>& paths) {
  std::string out;
  for (const std::string& p : paths) out += (out.empty() ? "" : ", ") + base_name(p);
  return out;
}

plot::Figure gains(const BalanceDesign& d, const std::string& sources) {
  plot::Figure f;
  f.title = fmt::format("boram gains: {}  (Ts = {} s, Q = diag({}, {}, {}, {}), R = {})", sources,
                        short_g(d.ts_s), short_g(d.weights.q(0)), short_g(d.weights.q(1)),
                        short_g(d.weights.q(2)), short_g(d.weights.q(3)), short_g(d.weights.r));
  f.columns = 2;
  const std::string open_name = "open loop: eig(Ad)";
  const std::string closed_name = "closed loop: eig(Ad - Bd K)";

  double reach = 1.0;
  for (const auto& z : d.open_loop_poles) reach = std::max(reach, std::abs(z));
  for (const auto& z : d.closed_loop_poles) reach = std::max(reach, std::abs(z));
  reach *= 1.15;

  Panel whole;
  whole.title = "z-plane";
  whole.x = Axis{"Re z", "", -reach, reach, false};
  whole.y = Axis{"Im z", "", -reach, reach, false};
  whole.equal_aspect = true;
  whole.key = "off";  // one legend, on the close-up, where there is room
  whole.series.push_back(unit_circle());
  whole.series.push_back(
      pole_series(open_name, d.open_loop_poles, Style::kCrosses, colour::kVermillion));
  whole.series.push_back(
      pole_series(closed_name, d.closed_loop_poles, Style::kCircles, colour::kBlue));
  std::vector<plot::Note> zoom_notes;
  // The slowest closed-loop pole sets how fast the robot recovers.
  if (!d.closed_loop_poles.empty()) {
    auto slowest =
        *std::max_element(d.closed_loop_poles.begin(), d.closed_loop_poles.end(),
                          [](const auto& a, const auto& b) { return std::abs(a) < std::abs(b); });
    PoleInfo info = describe_discrete_pole(slowest, d.ts_s);
    zoom_notes.push_back({fmt::format("slowest closed-loop pole |z| = {:.4f}, τ = {:.3g} s",
                                      info.magnitude, info.time_constant_s),
                          0.03, 0.79});
  }

  // Close-up: the poles of a balancing loop sampled fast cluster near z = 1.
  double lo = 1, hi = 0, im = 0;
  for (const auto* set : {&d.open_loop_poles, &d.closed_loop_poles}) {
    for (const auto& z : *set) {
      lo = std::min(lo, z.real());
      hi = std::max(hi, z.real());
      im = std::max(im, std::abs(z.imag()));
    }
  }
  double span = std::max(hi - lo, 0.02);
  Panel zoom;
  zoom.title = "close-up near the poles";
  zoom.x = Axis{"Re z", "", lo - 0.08 * span, hi + 0.08 * span, false};
  double half = std::max(im * 1.5, 0.12 * span);
  zoom.y = Axis{"Im z", "", -half, half, false};
  zoom.key = "bottom right";
  zoom.notes = zoom_notes;
  // Named as in the first panel (SVG tooltips), without a second legend.
  zoom.series.push_back(unit_circle());
  zoom.series.push_back(
      pole_series(open_name, d.open_loop_poles, Style::kCrosses, colour::kVermillion));
  zoom.series.push_back(
      pole_series(closed_name, d.closed_loop_poles, Style::kCircles, colour::kBlue));
  zoom.notes.push_back({fmt::format("K = [{}, {}, {}, {}]", short_g(d.K(0)), short_g(d.K(1)),
                                    short_g(d.K(2)), short_g(d.K(3))),
                        0.03, 0.95});
  zoom.notes.push_back({fmt::format("Nbar = {}", short_g(d.Nbar)), 0.03, 0.87});

  f.panels.push_back(whole);
  f.panels.push_back(zoom);

  // The loop broken at the plant input: |L| and arg L against frequency,
  // with the crossovers and the margins (core/margins.hpp).
  const LoopMargins& m = d.margins;
  const double nyquist = kPi / d.ts_s;
  double low = nyquist * 1e-4;
  for (double w : m.gain_crossovers_rad_s) low = std::min(low, w / 10);
  for (double w : m.phase_crossovers_rad_s) {
    if (w > 0) low = std::min(low, w / 10);
  }
  const auto response = loop_frequency_response(d.A_loop, d.B_loop, d.K_loop, d.ts_s, low, 600);
  Series mag{"|L|", {}, {}, Style::kLine, colour::kBlue};
  Series phase{"arg L", {}, {}, Style::kLine, colour::kBlue};
  for (const FrequencyPoint& p : response) {
    mag.x.push_back(p.omega_rad_s);
    mag.y.push_back(p.magnitude);
    phase.x.push_back(p.omega_rad_s);
    phase.y.push_back(p.phase_deg);
  }
  Panel gain_panel;
  gain_panel.title = "loop gain at the plant input, L = K (zI - Ad)^-1 Bd";
  gain_panel.x = Axis{"frequency", "rad/s", low, nyquist, true};
  gain_panel.y = Axis{"|L|", "", std::nullopt, std::nullopt, true};
  gain_panel.series.push_back(mag);
  gain_panel.hlines.push_back({1.0, "|L| = 1", colour::kGrey});
  for (double w : m.gain_crossovers_rad_s) {
    gain_panel.vlines.push_back({w, "gain crossover", colour::kGreen});
  }
  gain_panel.key = "off";
  auto margin_text = [](double v, const char* fmt_none) {
    return std::isfinite(v) ? short_g(v) : std::string(fmt_none);
  };
  gain_panel.notes.push_back(
      {fmt::format("gain margins: {} (lower) to {} (upper)",
                   m.gain_margin_lower > 0 ? short_g(m.gain_margin_lower) : std::string("none"),
                   margin_text(m.gain_margin_upper, "none")),
       0.03, 0.12});
  Panel phase_panel;
  phase_panel.title = "loop phase";
  phase_panel.x = Axis{"frequency", "rad/s", low, nyquist, true};
  phase_panel.y = Axis{"arg L", "deg", std::nullopt, std::nullopt, false};
  phase_panel.series.push_back(phase);
  for (double w : m.gain_crossovers_rad_s) {
    phase_panel.vlines.push_back({w, "", colour::kGreen});
  }
  for (double w : m.phase_crossovers_rad_s) {
    // Labelled where the label fits (not at the Nyquist frequency, the edge).
    if (w > low) {
      phase_panel.vlines.push_back(
          {w, w < 0.5 * nyquist ? "phase crossover" : "", colour::kVermillion});
    }
  }
  // -180 deg and its odd multiples across the plotted range.
  double lo_deg = 0, hi_deg = 0;
  for (const FrequencyPoint& p : response) {
    lo_deg = std::min(lo_deg, p.phase_deg);
    hi_deg = std::max(hi_deg, p.phase_deg);
  }
  for (int k = -5; k <= 5; ++k) {
    const double y = -180.0 + 360.0 * k;
    if (y >= lo_deg - 30 && y <= hi_deg + 30) {
      phase_panel.hlines.push_back({y, fmt::format("{} deg", y), colour::kGrey});
    }
  }
  phase_panel.key = "off";
  phase_panel.notes.push_back(
      {fmt::format("phase margin {} deg", margin_text(m.phase_margin_deg, "none")), 0.03, 0.19});
  phase_panel.notes.push_back(
      {fmt::format("delay margin {} ms, firmware {} ms",
                   std::isfinite(m.delay_margin_s) ? short_g(m.delay_margin_s * 1e3) : "none",
                   short_g(kFirmwareSampleToActuation_s * 1e3)),
       0.03, 0.11});
  f.panels.push_back(gain_panel);
  f.panels.push_back(phase_panel);
  f.height_px = 900;
  return f;
}

plot::Figure drop_weight(const DropWeightFit& fit, const EncoderTrace& trace,
                         const std::string& source, const std::string& wheel) {
  plot::Figure f;
  f.title = fmt::format("boram fit drop-weight: {} ({} wheel)", base_name(source), wheel);
  f.height_px = 760;
  const std::vector<double>& t = trace.t_s;
  std::vector<double> theta = drop_weight_measured_angle(trace, fit);
  std::vector<double> model(t.size()), model_rate(t.size()), residual(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    model[i] = drop_weight_fitted_angle(t[i], fit);
    model_rate[i] = drop_weight_fitted_rate(t[i], fit);
    residual[i] = (theta[i] - model[i]) / fit.quantum_rad;
  }
  double peak_rad_s = std::abs(fit.accel_rad_s2 * (fit.detach_time_s - fit.release_time_s));
  const TimedRates rate = measured_rate(t, theta, fit.quantum_rad);

  std::vector<plot::VerticalLine> events = {{fit.release_time_s, "release", colour::kGreen},
                                            {fit.detach_time_s, "detach", colour::kVermillion},
                                            {fit.stop_time_s, "stop", colour::kGrey}};

  Panel angle;
  angle.x = Axis{"time t", "s", std::nullopt, std::nullopt, false};
  angle.y = Axis{"wheel angle θ", "rad", std::nullopt, std::nullopt, false};
  angle.vlines = events;
  angle.series.push_back(
      plot::thinned(line("encoder angle (measured)", t, theta, colour::kBlack, Style::kPoints)));
  angle.series.push_back(
      plot::thinned(line("fitted model (eqs. 23-25)", t, model, colour::kBlue, Style::kLine, 2)));

  // The fitted values go in the panels' titles, clear of the data.
  angle.title = fmt::format(
      "J = {},  τf = {}", plus_minus(fit.inertia_kgm2, fit.inertia_kgm2_stddev, "kg·m²"),
      plus_minus(fit.friction_torque_Nm, fit.friction_torque_Nm_stddev, "N·m"));
  Panel rates;
  rates.title = fmt::format("a1 = {},  a2 = {}",
                            plus_minus(fit.accel_rad_s2, fit.accel_rad_s2_stddev, "rad/s²"),
                            plus_minus(fit.decel_rad_s2, fit.decel_rad_s2_stddev, "rad/s²"));
  rates.x = angle.x;
  // Headroom above the data for the legend.
  rates.y = Axis{"wheel rate ω", "rad/s", std::nullopt, 1.45 * peak_rad_s, false};
  rates.vlines = events;
  rates.series.push_back(plot::thinned(line(
      fmt::format("measured (≥ {} counts, ≥ {:.0f} ms)", kRateMinCounts, 1000 * rate_interval_s(t)),
      rate.t_s, rate.rate_rad_s, colour::kBlack, Style::kPoints)));
  rates.series.push_back(plot::thinned(
      line("fitted model: slopes a1, a2", t, model_rate, colour::kBlue, Style::kLine, 2)));

  Panel res;
  res.x = angle.x;
  double worst = 0.5;
  for (double r : residual) worst = std::isfinite(r) ? std::max(worst, std::abs(r)) : worst;
  // Symmetric about zero; the RMS in the title, so no legend covers the data.
  res.title =
      fmt::format("residual: measured − model, RMS {:.3f} counts", fit.rmse_rad / fit.quantum_rad);
  res.y = Axis{"residual", "counts", -1.25 * worst, 1.25 * worst, false};
  res.vlines = events;
  // Labelled under the lower bound: the data stay above it, the events' labels
  // are at the top.
  res.hlines = {{0.5, "", colour::kGrey}, {-0.5, "±½ count (quantisation)", colour::kGrey}};
  res.key = "off";
  res.series.push_back(
      plot::thinned(line("measured − model", t, residual, colour::kVermillion, Style::kPoints)));

  f.panels = {angle, rates, res};
  return f;
}

plot::Figure torque_speed(const std::vector<TorqueSpeedRun>& runs,
                          const std::vector<TorqueSpeedCurve>& curves, std::size_t reference,
                          const std::string& sources) {
  plot::Figure f;
  f.title = "boram fit torque-speed: " + sources;
  f.columns = 2;
  f.width_px = 1100;  // room for the lines' legend inside their panel
  Panel spin;
  spin.title = "spin-ups: points measured, lines fitted";
  spin.x = Axis{"time since the step started", "s", std::nullopt, std::nullopt, false};
  spin.y = Axis{"wheel speed ω", "rad/s", std::nullopt, std::nullopt, false};
  spin.key = "off";  // the colours are named in the lines' legend
  Panel lines;
  lines.title = "torque-speed lines (eq. 26) per duty; K [N·m/A], R [Ω]";
  lines.x = Axis{"wheel speed ω", "rad/s", std::nullopt, std::nullopt, false};
  lines.y = Axis{"torque τ", "N·m", std::nullopt, std::nullopt, false};

  double tau_max = 0;
  for (const TorqueSpeedCurve& c : curves) {
    tau_max = std::max({tau_max, std::abs(torque_speed_line(c, 0.0)),
                        std::abs(torque_speed_line(c, c.final_speed_rad_s))});
  }
  // Headroom above the lines for one legend row per curve.
  lines.y.max = tau_max * (1.15 + 0.085 * static_cast<double>(curves.size()));
  lines.y.min = 0.0;
  // One PWM frequency is named once, in the figure's title; several, per
  // curve. The units are in the lines' title, so that the legend fits inside
  // the lines' panel.
  const bool one_pwm = std::all_of(curves.begin(), curves.end(), [&](const TorqueSpeedCurve& c) {
    return c.pwm_hz == curves.front().pwm_hz;
  });
  if (one_pwm && !curves.empty() && curves.front().pwm_hz > 0) {
    f.title += fmt::format(" ({:g} Hz)", curves.front().pwm_hz);
  }
  for (std::size_t i = 0; i < curves.size(); ++i) {
    const TorqueSpeedCurve& c = curves[i];
    const char* col = curve_colour(i);
    std::string name = duty_label(c);
    if (c.pwm_hz > 0 && !one_pwm) name += fmt::format(", {:g} Hz", c.pwm_hz);
    // The measured rate over the step, from the run it was fitted on.
    auto run = std::find_if(runs.begin(), runs.end(),
                            [&](const TorqueSpeedRun& r) { return r.source == c.source; });
    if (run != runs.end()) {
      const TimedRates rate = measured_rate(run->t_s, run->angle_rad, run->encoder_resolution_rad);
      Series measured = line("", {}, {}, col, Style::kPoints);
      Series fitted = line(name, {}, {}, col, Style::kLine, 2);
      for (std::size_t k = 0; k < rate.t_s.size(); ++k) {
        const double tau = rate.t_s[k] - c.start_s;
        if (tau < 0 || tau > c.duration_s) continue;
        measured.x.push_back(tau);
        measured.y.push_back(rate.rate_rad_s[k]);
      }
      for (std::size_t k = 0; k < run->t_s.size(); ++k) {
        const double tau = run->t_s[k] - c.start_s;
        if (tau < 0 || tau > c.duration_s) continue;
        fitted.x.push_back(tau);
        fitted.y.push_back(spin_up_speed(c, run->t_s[k]));
      }
      spin.series.push_back(plot::thinned(measured, 1500));
      spin.series.push_back(plot::thinned(fitted, 1500));
    }
    // "33.3 %, 3921 Hz: K 0.4198, R 119.2 (ref.)": short enough for eight
    // rows inside the panel.
    std::string line_name =
        fmt::format("{:.1f} %{}: K {:.4g}, R {:.4g}{}", 100 * c.duty,
                    c.pwm_hz > 0 && !one_pwm ? fmt::format(", {:g} Hz", c.pwm_hz) : "",
                    c.K_Nm_per_A, c.R_ohm, i == reference ? " (ref.)" : "");
    lines.series.push_back(
        line(line_name, {0.0, c.final_speed_rad_s},
             {torque_speed_line(c, 0.0), torque_speed_line(c, c.final_speed_rad_s)}, col,
             Style::kLinePoints, i == reference ? 3.0 : 1.6));
  }
  f.panels = {spin, lines};
  return f;
}

plot::Figure compare_pwm(const std::vector<PwmGroup>& groups, const std::string& sources) {
  plot::Figure f;
  f.title = "boram compare-pwm: " + sources;
  // One row when the slopes and the frequencies fit in three panels, so that
  // no quarter of the figure is left empty; else rows of two.
  const std::size_t panels = groups.size() + 1;
  f.columns = panels <= 3 ? static_cast<int>(panels) : 2;
  f.width_px = panels == 3 ? 1350 : 900;
  f.height_px = panels <= 3 ? 480 : 380 * static_cast<int>((panels + 1) / 2);
  // Shared axes, so that the frequencies compare at a glance.
  double w_lo = 0, w_hi = 0, tau_lo = 0, tau_hi = 0;
  for (const PwmGroup& g : groups) {
    for (const TorqueSpeedCurve& c : g.curves) {
      w_lo = std::min(w_lo, c.final_speed_rad_s);
      w_hi = std::max(w_hi, c.final_speed_rad_s);
      for (double tau : {torque_speed_line(c, 0.0), torque_speed_line(c, c.final_speed_rad_s)}) {
        tau_lo = std::min(tau_lo, tau);
        tau_hi = std::max(tau_hi, tau);
      }
    }
  }
  double w_pad = 0.05 * (w_hi - w_lo), tau_pad = 0.08 * (tau_hi - tau_lo);

  Panel slopes;
  slopes.title = "slopes of the lines (an ideal motor's are all -K²/R)";
  slopes.x = Axis{"duty", "%", std::nullopt, std::nullopt, false};
  // In mN·m·s/rad, so that the tick labels leave the axis label room.
  slopes.y = Axis{"slope", "mN·m·s/rad", std::nullopt, std::nullopt, false};
  std::size_t colour_index = 0;
  for (const PwmGroup& g : groups) {
    std::vector<const TorqueSpeedCurve*> sorted;
    for (const auto& c : g.curves) sorted.push_back(&c);
    std::sort(sorted.begin(), sorted.end(),
              [](const auto* a, const auto* b) { return a->duty < b->duty; });
    Series s =
        line(fmt::format("{:g} Hz: spread {}", g.pwm_hz,
                         std::isfinite(g.slope_spread) ? fmt::format("{:.3g}", g.slope_spread)
                                                       : std::string("-")),
             {}, {}, curve_colour(colour_index++), Style::kLinePoints, 2);
    for (const auto* c : sorted) {
      s.x.push_back(100 * c->duty);
      s.y.push_back(1e3 * c->slope_Nm_s_per_rad);
    }
    slopes.series.push_back(s);
  }
  f.panels.push_back(slopes);

  for (const PwmGroup& g : groups) {
    Panel p;
    p.title = fmt::format("{:g} Hz{}", g.pwm_hz, g.recommended ? " (recommended)" : "");
    p.x = Axis{"wheel speed ω", "rad/s", w_lo - w_pad, w_hi + w_pad, false};
    p.y = Axis{"torque τ", "mN·m", 1e3 * (tau_lo - tau_pad), 1e3 * (tau_hi + tau_pad), false};
    for (std::size_t i = 0; i < g.curves.size(); ++i) {
      const TorqueSpeedCurve& c = g.curves[i];
      p.series.push_back(
          line(fmt::format("{}{}", duty_label(c), i == g.reference ? " (ref.)" : ""),
               {0.0, c.final_speed_rad_s},
               {1e3 * torque_speed_line(c, 0.0), 1e3 * torque_speed_line(c, c.final_speed_rad_s)},
               curve_colour(i), Style::kLinePoints, i == g.reference ? 3.0 : 1.6));
    }
    p.notes.push_back({std::isfinite(g.slope_spread)
                           ? fmt::format("slope spread {:.3g} (σ / |mean|)", g.slope_spread)
                           : std::string("one curve: no spread"),
                       0.03, 0.08});
    f.panels.push_back(p);
  }
  return f;
}

plot::Figure simulate(const ClosedLoopResult& r, const Scenario& sc, const std::string& sources) {
  plot::Figure f;
  f.title = fmt::format("boram simulate: {}: {}", sources,
                        r.stayed_up ? "stayed up" : fmt::format("FELL at {:.3f} s", r.fall_time_s));
  f.height_px = 800;
  std::vector<double> t, x, x_ref, theta, v_left, v_right;
  bool two_voltages = false;
  for (const TraceRow& row : r.trace) {
    t.push_back(row.t_s);
    x.push_back(row.x_m);
    x_ref.push_back(row.x_ref_m);
    theta.push_back(row.theta_rad);
    v_left.push_back(row.v_left_V);
    v_right.push_back(row.v_right_V);
    two_voltages = two_voltages || std::abs(row.v_left_V - row.v_right_V) > 1e-9;
  }
  std::vector<plot::VerticalLine> events;
  if (sc.x_step_m != 0 && sc.x_step_time_s < r.duration_s) {
    events.push_back({sc.x_step_time_s, "x_ref step", colour::kGrey});
  }
  if (sc.theta_step_rad != 0 && sc.theta_step_time_s < r.duration_s) {
    events.push_back({sc.theta_step_time_s, "θ step", colour::kGrey});
  }
  if (!r.stayed_up && std::isfinite(r.fall_time_s)) {
    events.push_back({r.fall_time_s, "fell", colour::kVermillion});
  }
  // Saturation: the samples where the applied voltage sits at the limit,
  // merged into intervals (gaps under 20 ms bridged).
  std::vector<plot::Band> bands;
  const double limit = r.voltage_limit_V;
  for (std::size_t i = 0; limit > 0 && i + 1 < t.size(); ++i) {
    bool sat =
        std::abs(v_left[i]) >= limit * (1 - 1e-6) || std::abs(v_right[i]) >= limit * (1 - 1e-6);
    if (!sat) continue;
    if (!bands.empty() && t[i] - bands.back().x1 < 0.02) {
      bands.back().x1 = t[i + 1];
    } else {
      bands.push_back({t[i], t[i + 1]});
    }
  }

  Panel px;
  px.x = Axis{"time t", "s", 0.0, r.duration_s, false};
  px.y = Axis{"wheel position x", "m", std::nullopt, std::nullopt, false};
  px.vlines = events;
  px.series.push_back(plot::thinned(line("x (true)", t, x, colour::kBlue, Style::kLine, 2)));
  px.series.push_back(
      plot::thinned(line("reference x_ref", t, x_ref, colour::kBlack, Style::kDashed, 1.4)));
  // In words where there is no number: a step that never settled, a robot
  // that fell (no final error).
  px.title = fmt::format(
      "wheel position: {}, {}",
      std::isfinite(r.settling_time_s) ? fmt::format("settling time {:.2f} s", r.settling_time_s)
                                       : std::string("never settled within 2 %"),
      std::isfinite(r.final_x_error_m) ? fmt::format("final x error {:.3g} m", r.final_x_error_m)
                                       : fmt::format("fell at {:.2f} s", r.fall_time_s));

  Panel pt;
  pt.x = px.x;
  pt.y = Axis{"body angle θ", "rad", std::nullopt, std::nullopt, false};
  pt.vlines = events;
  pt.series.push_back(plot::thinned(line("θ", t, theta, colour::kVermillion, Style::kLine, 2)));
  pt.title =
      fmt::format("body angle: max |θ| = {:.3g} rad; body-rate pulses of {:g} rad/s every {:g} s",
                  r.max_abs_theta_rad, sc.impulse_rad_s, sc.impulse_period_s);

  Panel pv;
  pv.x = px.x;
  pv.y = Axis{"motor voltage v", "V", -1.15 * limit, 1.15 * limit, false};
  if (!(limit > 0)) pv.y = Axis{"motor voltage v", "V", std::nullopt, std::nullopt, false};
  pv.vlines = events;
  pv.hlines = {{limit, fmt::format("supply limit ±{:g} V", limit), colour::kGrey},
               {-limit, "", colour::kGrey}};
  pv.title =
      fmt::format("motor voltage: {:.1f} % of the samples saturated (max |v| asked {:.3g} V)",
                  100 * r.saturation_fraction, r.max_abs_voltage_V);
  pv.bands = bands;
  pv.bands_name = fmt::format("saturated ({:.1f} % of samples)", 100 * r.saturation_fraction);
  pv.series.push_back(plot::thinned(line(two_voltages ? "v left" : "v (both motors)", t, v_left,
                                         colour::kGreen, Style::kLine, 1.6)));
  if (two_voltages) {
    pv.series.push_back(
        plot::thinned(line("v right", t, v_right, colour::kPurple, Style::kDashed, 1.4)));
  }
  f.panels = {px, pt, pv};
  return f;
}

plot::Figure kalman(const ImuAnalysis& a, const std::string& source) {
  plot::Figure f;
  const ImuTrace& tr = a.trace;
  f.title =
      fmt::format("boram kalman: {}: Q_angle {:g}, Q_gyro {:g}, R_angle {:g}", source,
                  a.tuning.q_angle_rad2_per_s, a.tuning.q_gyro_rad2_per_s3, a.tuning.r_angle_rad2);
  f.height_px = 700;
  const double t_end = tr.t_s.empty() ? 1.0 : tr.t_s.back();
  std::vector<plot::Band> still;
  if (a.still.count > 0) still.push_back({a.still.t_start_s, a.still.t_end_s});

  Panel pa;
  pa.x = Axis{"time t", "s", tr.t_s.empty() ? 0.0 : tr.t_s.front(), t_end, false};
  pa.y = Axis{"body angle", "rad", std::nullopt, std::nullopt, false};
  pa.bands = still;
  pa.bands_name = "stillest stretch";
  pa.bands_colour = colour::kGrey;
  pa.series.push_back(plot::thinned(
      line("accelerometer (eq. 21)", tr.t_s, tr.accel_angle_rad, colour::kSky, Style::kLine, 1)));
  pa.series.push_back(plot::thinned(
      line("gyro integrated", tr.t_s, tr.gyro_angle_rad, colour::kOrange, Style::kDashed, 1.6)));
  pa.series.push_back(plot::thinned(
      line("Kalman filter", tr.t_s, tr.kalman_angle_rad, colour::kBlue, Style::kLine, 2)));
  pa.title = fmt::format(
      "angle: filter minus accelerometer {:.3g} rad RMS; gyro drift {:+.3g} rad at the end",
      a.summary.rms_kalman_minus_accel_rad, a.summary.gyro_drift_rad);

  Panel pb;
  pb.x = pa.x;
  pb.y = Axis{"gyro bias", "rad/s", std::nullopt, std::nullopt, false};
  pb.bands = still;
  pb.bands_name = "stillest stretch";
  pb.bands_colour = colour::kGrey;
  pb.hlines = {{a.still.gyro_bias_rad_s,
                fmt::format("still-stretch bias {:+.4g} rad/s", a.still.gyro_bias_rad_s),
                colour::kGrey}};
  pb.series.push_back(plot::thinned(line("filter's bias estimate", tr.t_s, tr.kalman_bias_rad_s,
                                         colour::kVermillion, Style::kLine, 1.6)));
  pb.title = fmt::format("gyro bias: the filter ends at {:+.4g} rad/s", a.summary.final_bias_rad_s);
  f.panels = {pa, pb};
  return f;
}

plot::Figure validation(const std::vector<ValidationTrace>& traces, const std::string& model) {
  plot::Figure f;
  f.title = "boram validate: " + model;
  f.columns = 1;
  f.height_px = 300 * static_cast<int>(2 * traces.size());
  for (const ValidationTrace& t : traces) {
    Panel speed;
    speed.title = fmt::format("{}: fit {:.1f} % (simulated open loop from the first row)", t.name,
                              t.fit_percent);
    speed.x = Axis{"time", "s", std::nullopt, std::nullopt, false};
    speed.y = Axis{"wheel speed ω", "rad/s", std::nullopt, std::nullopt, false};
    speed.series.push_back(plot::thinned(
        line("measured", t.t_s, t.measured_rad_s, plot::colour::kBlack, Style::kPoints)));
    speed.series.push_back(plot::thinned(
        line("predicted", t.t_s, t.predicted_rad_s, plot::colour::kVermillion, Style::kLine, 2)));
    Panel residual;
    residual.title = "residual: measured minus predicted";
    residual.x = speed.x;
    residual.y = Axis{"ω − ω̂", "rad/s", std::nullopt, std::nullopt, false};
    std::vector<double> e(t.t_s.size());
    for (std::size_t i = 0; i < e.size(); ++i) e[i] = t.measured_rad_s[i] - t.predicted_rad_s[i];
    residual.series.push_back(
        plot::thinned(line("", t.t_s, e, plot::colour::kBlue, Style::kLine, 1)));
    residual.hlines.push_back({0.0, "", plot::colour::kGrey});
    f.panels.push_back(std::move(speed));
    f.panels.push_back(std::move(residual));
  }
  return f;
}

plot::Figure motor_model(const MotorModelFit& fit, const std::vector<MotorRun>& runs,
                         const std::string& sources) {
  const StructureFit& chosen = fit.candidates.at(fit.chosen);
  const WheelModel& model = chosen.model;
  plot::Figure f;
  f.title = fmt::format("boram fit motor: {}  (chosen: {})", sources, label(chosen));
  f.columns = 1;
  f.height_px = 820;
  std::vector<double> pwm;
  for (const MotorRun& r : runs) {
    if (std::find(pwm.begin(), pwm.end(), r.pwm_hz) == pwm.end()) pwm.push_back(r.pwm_hz);
  }
  const StructureFit* ideal = nullptr;
  for (const StructureFit& c : fit.candidates) {
    if (c.structure == DriveStructure::kIdeal && c.converged && &c != &chosen) ideal = &c;
  }
  constexpr int kPoints = 241;
  std::vector<double> duty(kPoints);
  for (int i = 0; i < kPoints; ++i)
    duty[static_cast<std::size_t>(i)] = -1.0 + 2.0 * i / (kPoints - 1);
  const char* colours[] = {plot::colour::kVermillion, plot::colour::kBlue, plot::colour::kGreen,
                           plot::colour::kPurple};

  Panel speed;
  speed.title = "steady wheel speed against the commanded duty";
  speed.x = Axis{"duty", "", -1.0, 1.0, false};
  speed.y = Axis{"steady speed ω", "rad/s", std::nullopt, std::nullopt, false};
  speed.key = "top left";
  Panel volts;
  volts.title = "mean voltage across the motor";
  volts.x = speed.x;
  volts.y = Axis{"mean motor voltage", "V", std::nullopt, std::nullopt, false};
  volts.key = "top left";
  std::vector<double> ideal_volts(duty.size());
  for (std::size_t i = 0; i < duty.size(); ++i) ideal_volts[i] = duty[i] * model.supply_V;
  volts.series.push_back(line("duty x supply (the paper's eq. 26)", duty, ideal_volts,
                              plot::colour::kGrey, Style::kDashed, 1.4));
  for (std::size_t k = 0; k < pwm.size(); ++k) {
    const char* col = colours[k % 4];
    std::vector<double> w(duty.size()), v_rest(duty.size()), v_run(duty.size());
    for (std::size_t i = 0; i < duty.size(); ++i) {
      w[i] = steady_speed_rad_s(model, duty[i], pwm[k]);
      v_rest[i] =
          hbridge_mean_voltage_V(model.motor, model.drive, duty[i], pwm[k], model.supply_V, 0);
      v_run[i] = hbridge_mean_voltage_V(model.motor, model.drive, duty[i], pwm[k], model.supply_V,
                                        model.motor.K_Nm_per_A * w[i]);
    }
    const std::string at = fmt::format("{:g} Hz", pwm[k]);
    speed.series.push_back(line("model, " + at, duty, w, col, Style::kLine, 2));
    volts.series.push_back(line("at rest, " + at, duty, v_rest, col, Style::kDashed, 1.4));
    volts.series.push_back(line("at the steady speed, " + at, duty, v_run, col, Style::kLine, 2));
    if (ideal != nullptr) {
      std::vector<double> wi(duty.size());
      for (std::size_t i = 0; i < duty.size(); ++i) {
        wi[i] = steady_speed_rad_s(ideal->model, duty[i], pwm[k]);
      }
      speed.series.push_back(line("ideal drive fitted, " + at, duty, wi, col, Style::kDashed, 1.2));
    }
    std::vector<double> md, mw;
    for (const MotorRun& r : runs) {
      if (r.pwm_hz != pwm[k]) continue;
      for (const SteadySegment& s : steady_segments(r)) {
        md.push_back(s.duty);
        mw.push_back(s.speed_rad_s);
      }
    }
    if (!md.empty())
      speed.series.push_back(line("measured, " + at, md, mw, col, Style::kCircles, 1.6));
  }
  speed.hlines.push_back({0.0, "", plot::colour::kGrey});
  volts.hlines.push_back({0.0, "", plot::colour::kGrey});
  if (fit.dead_band_duty.size() == 2) {
    speed.notes.push_back({fmt::format("dead band: duty {:.3f} forward, {:.3f} backward",
                                       fit.dead_band_duty[0], fit.dead_band_duty[1]),
                           0.55, 0.1});
  }
  f.panels.push_back(std::move(speed));
  f.panels.push_back(std::move(volts));
  return f;
}

plot::Figure swing(const SwingFit& fit, const std::string& sources) {
  plot::Figure f;
  f.title = "boram fit swing: " + sources;
  f.columns = 1;
  f.height_px = 280 * static_cast<int>(2 * fit.runs.size());
  for (const SwingRunFit& r : fit.runs) {
    Panel angle;
    angle.title = r.added_mass_kg > 0 ? fmt::format("{}: {:g} kg added at {:g} m", r.name,
                                                    r.added_mass_kg, r.added_mass_distance_m)
                                      : fmt::format("{}: the plain body", r.name);
    angle.x = Axis{"time", "s", std::nullopt, std::nullopt, false};
    angle.y = Axis{"body angle θ − π", "rad", std::nullopt, std::nullopt, false};
    angle.series.push_back(plot::thinned(
        line("encoders", r.t_s, r.theta_measured_rad, plot::colour::kBlack, Style::kPoints)));
    angle.series.push_back(plot::thinned(line("fitted pendulum", r.t_s, r.theta_model_rad,
                                              plot::colour::kVermillion, Style::kLine, 1.5)));
    Panel residual;
    residual.title = fmt::format("residual: {:.3f} counts RMS (quantisation alone 0.289)",
                                 r.enc_rms_rad / r.encoder_quantum_rad);
    residual.x = angle.x;
    residual.y = Axis{"measured − fitted", "counts", std::nullopt, std::nullopt, false};
    std::vector<double> e(r.t_s.size());
    for (std::size_t i = 0; i < e.size(); ++i) {
      e[i] = (r.theta_measured_rad[i] - r.theta_model_rad[i]) / r.encoder_quantum_rad;
    }
    residual.series.push_back(
        plot::thinned(line("", r.t_s, e, plot::colour::kBlue, Style::kLine, 1)));
    residual.hlines.push_back({0.0, "", plot::colour::kGrey});
    residual.key = "off";
    f.panels.push_back(std::move(angle));
    f.panels.push_back(std::move(residual));
  }
  return f;
}

plot::Figure servo(const ServoResponse& r, const ServoController& c, double supply_V, bool linear,
                   const std::string& sources) {
  plot::Figure f;
  f.title = fmt::format("boram servo: {} ({} loop)", sources, linear ? "linear" : "nonlinear");
  f.columns = 1;
  f.height_px = 760;
  Panel angle;
  auto t = [](double v) {
    return std::isfinite(v) ? fmt::format("{:.3f} s", v) : std::string("not reached");
  };
  angle.title = fmt::format(
      "C(z) gain {:.4g}, {} zeros, {} poles: overshoot {:.1f} %, rise {}, "
      "settling (2 %) {}",
      c.gain, c.zeros.size(), c.poles.size(), r.overshoot_percent, t(r.rise_time_s),
      t(r.settling_time_s));
  angle.x = Axis{"time", "s", std::nullopt, std::nullopt, false};
  angle.y = Axis{"shaft angle θ", "rad", std::nullopt, std::nullopt, false};
  angle.series.push_back(
      line("reference", r.t_s, r.reference_rad, plot::colour::kGrey, Style::kDashed, 1.4));
  if (!linear) {
    angle.series.push_back(
        line("encoder", r.t_s, r.measured_rad, plot::colour::kBlack, Style::kPoints));
  }
  angle.series.push_back(line(linear ? "θ" : "θ (the shaft)", r.t_s, r.theta_rad,
                              plot::colour::kVermillion, Style::kLine, 2));
  Panel volts;
  volts.title = fmt::format("motor voltage: peak |u| asked {:.2f} V", r.peak_abs_voltage_V);
  volts.x = angle.x;
  volts.y = Axis{"u", "V", std::nullopt, std::nullopt, false};
  volts.series.push_back(line("asked", r.t_s, r.voltage_V, plot::colour::kBlue, Style::kLine, 1.5));
  if (!linear) {
    volts.series.push_back(
        line("applied", r.t_s, r.applied_V, plot::colour::kGreen, Style::kDashed, 1.5));
  }
  volts.hlines.push_back({supply_V, "supply limit", plot::colour::kGrey});
  volts.hlines.push_back({-supply_V, "", plot::colour::kGrey});
  f.panels.push_back(std::move(angle));
  f.panels.push_back(std::move(volts));
  return f;
}

plot::Figure servo_compare(const ServoRun& run, const std::array<ServoWheelComparison, 2>& wheels,
                           const std::string& model, const std::string& sources) {
  plot::Figure f;
  f.title = fmt::format("boram servo --compare: {} against {} ({})", run.name, sources, model);
  f.columns = 2;
  f.height_px = 760;
  const std::vector<double> reference(run.t_s.size(), run.step_rad);
  Panel angles[2], volts[2];
  for (std::size_t w = 0; w < 2; ++w) {
    const ServoWheelComparison& c = wheels[w];
    const char* name = w == 0 ? "left" : "right";
    Panel& a = angles[w];
    a.title = std::isfinite(c.fit_percent) ? fmt::format("{} wheel: fit {:.1f} %, RMS {:.3f} rad",
                                                         name, c.fit_percent, c.rms_error_rad)
                                           : fmt::format("{} wheel: never moved", name);
    a.x = Axis{"time", "s", std::nullopt, std::nullopt, false};
    a.y = Axis{"encoder angle", "rad", std::nullopt, std::nullopt, false};
    a.series.push_back(
        line("reference", run.t_s, reference, plot::colour::kGrey, Style::kDashed, 1.4));
    a.series.push_back(
        line("measured", run.t_s, run.angle_rad[w], plot::colour::kBlack, Style::kPoints));
    a.series.push_back(line("model", c.simulated.t_s, c.simulated.measured_rad,
                            plot::colour::kVermillion, Style::kLine, 2));
    Panel& v = volts[w];
    v.title = fmt::format("{} motor voltage", name);
    v.x = a.x;
    // The supply's limits inside the axis, whatever the voltages reached.
    v.y = Axis{"u", "V", -1.15 * run.supply_V, 1.15 * run.supply_V, false};
    v.series.push_back(
        line("measured", run.t_s, run.voltage_V[w], plot::colour::kBlack, Style::kPoints));
    v.series.push_back(line("model", c.simulated.t_s, c.simulated.applied_V,
                            plot::colour::kVermillion, Style::kLine, 1.5));
    v.hlines.push_back({run.supply_V, "supply limit", plot::colour::kGrey});
    v.hlines.push_back({-run.supply_V, "", plot::colour::kGrey});
  }
  for (auto& a : angles) f.panels.push_back(std::move(a));
  for (auto& v : volts) f.panels.push_back(std::move(v));
  return f;
}

}  // namespace boram::figures
