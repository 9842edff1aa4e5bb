#include "io/figures.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <complex>

namespace boram::figures {
namespace {

using plot::Axis;
using plot::Panel;
using plot::Series;
using plot::Style;
namespace colour = plot::colour;

std::string short_g(double v) { return fmt::format("{:.4g}", v); }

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
  return f;
}

}  // namespace boram::figures
