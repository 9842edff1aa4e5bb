#include "core/servo_loop.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/error.hpp"
#include "core/plant.hpp"

namespace boram {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// prod (z - r_i) as coefficients of z^n, z^(n-1), ..., 1.
std::vector<double> poly(const std::vector<double>& roots) {
  std::vector<double> c = {1};
  for (double r : roots) {
    std::vector<double> next(c.size() + 1, 0);
    for (std::size_t i = 0; i < c.size(); ++i) {
      next[i] += c[i];
      next[i + 1] -= r * c[i];
    }
    c = next;
  }
  return c;
}

// A comma-separated list of finite numbers; `context` starts the message
// of the error that names the item that is not one.
std::vector<double> numbers(const std::string& list, const std::string& what,
                            const std::string& context) {
  std::vector<double> out;
  std::stringstream in(list);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (item.empty()) continue;
    try {
      std::size_t used = 0;
      const double v = std::stod(item, &used);
      if (used != item.size() || !std::isfinite(v)) throw std::invalid_argument(item);
      out.push_back(v);
    } catch (const std::exception&) {
      throw Error(fmt::format("{}: {} '{}' is not a number", context, what, item));
    }
  }
  return out;
}

}  // namespace

ServoController parse_controller(const std::string& text) {
  ServoController c;
  if (text.rfind("p:", 0) == 0) {
    const auto v = numbers(text.substr(2), "the gain", fmt::format("the controller '{}'", text));
    if (v.size() != 1) {
      throw Error(fmt::format("the controller '{}': p:GAIN takes one gain, e.g. p:2", text));
    }
    c.gain = v[0];
    return c;
  }
  if (text.rfind("zpk:", 0) == 0) {
    std::vector<std::string> parts;
    std::stringstream in(text.substr(4));
    std::string part;
    while (std::getline(in, part, ':')) parts.push_back(part);
    if (text.back() == ':') parts.emplace_back();
    if (parts.size() != 3) {
      throw Error(fmt::format(
          "the controller '{}': zpk:GAIN:Z1,Z2,...:P1,P2,... takes a gain, the zeros and the "
          "poles, e.g. zpk:7.2686:-0.9733,0.9038:0.71,-0.98",
          text));
    }
    const auto g = numbers(parts[0], "the gain", fmt::format("the controller '{}'", text));
    if (g.size() != 1) {
      throw Error(fmt::format("the controller '{}': zpk: one gain before the first ':'", text));
    }
    c.gain = g[0];
    c.zeros = numbers(parts[1], "a zero", fmt::format("the controller '{}'", text));
    c.poles = numbers(parts[2], "a pole", fmt::format("the controller '{}'", text));
    return c;
  }
  throw Error(fmt::format("the controller '{}': expected p:GAIN or zpk:GAIN:ZEROS:POLES", text));
}

ServoSpec parse_servo_spec(const std::string& text) {
  ServoSpec s;
  bool has_o = false, has_s = false;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq);
    const auto v = eq == std::string::npos ? std::vector<double>{}
                                           : numbers(item.substr(eq + 1), key, "the spec");
    if (v.size() != 1) throw Error(fmt::format("'{}' is not KEY=NUMBER", item));
    if (key == "overshoot") {
      s.overshoot_percent = v[0];
      has_o = true;
    } else if (key == "settling") {
      s.settling_time_s = v[0];
      has_s = true;
    } else {
      throw Error(fmt::format("unknown key '{}' (overshoot, settling)", key));
    }
  }
  if (!has_o || !has_s) throw Error("the spec needs overshoot=PCT,settling=S");
  if (!(s.overshoot_percent >= 0) || !(s.settling_time_s > 0)) {
    throw Error("the overshoot must be >= 0 % and the settling time > 0 s");
  }
  return s;
}

std::string controller_text(const ServoController& c) {
  if (c.zeros.empty() && c.poles.empty()) return fmt::format("p:{:.9g}", c.gain);
  auto join = [](const std::vector<double>& v) {
    std::string s;
    for (double x : v) s += fmt::format("{}{:.9g}", s.empty() ? "" : ",", x);
    return s;
  };
  return fmt::format("zpk:{:.9g}:{}:{}", c.gain, join(c.zeros), join(c.poles));
}

StepMetrics step_metrics(const std::vector<double>& t_s, const std::vector<double>& theta,
                         double step) {
  StepMetrics r;
  const std::size_t n = std::min(t_s.size(), theta.size());
  double peak = 0;
  for (std::size_t k = 0; k < n; ++k) peak = std::max(peak, theta[k] / step);
  r.overshoot_percent = std::max(0.0, 100 * (peak - 1));
  auto crossing = [&](double level) {
    for (std::size_t k = 1; k < n; ++k) {
      const double a = theta[k - 1] / step, b = theta[k] / step;
      if (a < level && b >= level)
        return t_s[k - 1] + (t_s[k] - t_s[k - 1]) * (level - a) / (b - a);
    }
    return kNaN;
  };
  r.rise_time_s = crossing(0.9) - crossing(0.1);
  std::size_t last_out = n;
  for (std::size_t k = 0; k < n; ++k) {
    if (std::abs(theta[k] - step) > 0.02 * std::abs(step)) last_out = k;
  }
  if (last_out == n) {
    r.settling_time_s = 0;
  } else if (last_out + 1 >= n) {
    r.settling_time_s = kNaN;  // still outside at the end
  } else {
    r.settling_time_s = t_s[last_out + 1];
  }
  r.final_error_rad = n ? step - theta[n - 1] : 0;
  return r;
}

double fit_percent(const std::vector<double>& y, const std::vector<double>& y_sim) {
  if (y.size() != y_sim.size() || y.empty()) {
    throw Error(fmt::format("the fit compares {} measured samples with {} simulated", y.size(),
                            y_sim.size()));
  }
  double mean = 0;
  for (double v : y) mean += v / static_cast<double>(y.size());
  double err = 0, spread = 0;
  for (std::size_t k = 0; k < y.size(); ++k) {
    err += (y[k] - y_sim[k]) * (y[k] - y_sim[k]);
    spread += (y[k] - mean) * (y[k] - mean);
  }
  if (!(spread > 0)) throw Error("the measured response is constant: there is nothing to fit");
  return 100 * (1 - std::sqrt(err / spread));
}

bp_servo firmware_servo(const ServoController& c, double step_rad, double supply_V,
                        int encoder_cpr) {
  if (!(supply_V > 0) || encoder_cpr <= 0) {
    throw Error(
        fmt::format("the firmware's controller needs a supply > 0 V and encoder counts > 0 "
                    "(got {} V, {} counts)",
                    supply_V, encoder_cpr));
  }
  const DifferenceEquation de = difference_equation(c);
  const std::size_t n = de.a.size() - 1;
  if (n > BP_SERVO_MAX_ORDER) {
    throw Error(fmt::format("the controller has {} poles: the logging firmware runs at most {}", n,
                            BP_SERVO_MAX_ORDER));
  }
  const double rad_per_count = 2 * kPi / encoder_cpr;
  const double counts = std::round(step_rad / rad_per_count);
  if (!(std::abs(counts) >= 1) || std::abs(counts) > 16000) {
    throw Error(fmt::format(
        "the step of {} rad is {} encoder counts at {} counts per revolution: the firmware needs "
        "1 to 16000",
        step_rad, counts, encoder_cpr));
  }
  bp_servo s{};
  s.order = static_cast<std::uint8_t>(n);
  s.step_counts = static_cast<std::int16_t>(counts);
  const double scale = rad_per_count * 255 / supply_V;  // (V/rad) to (duty steps/count)
  for (std::size_t j = 0; j <= n; ++j) s.b[j] = static_cast<float>(de.b[j] * scale);
  for (std::size_t j = 1; j <= n; ++j) s.a[j - 1] = static_cast<float>(de.a[j]);
  return s;
}

double firmware_step_rad(const bp_servo& s, int encoder_cpr) {
  return s.step_counts * 2 * kPi / encoder_cpr;
}

DifferenceEquation difference_equation(const ServoController& c) {
  if (c.zeros.size() > c.poles.size()) {
    throw Error(
        fmt::format("the controller has {} zeros and {} poles: it must not have more "
                    "zeros than poles (it could not be computed from past samples)",
                    c.zeros.size(), c.poles.size()));
  }
  bool finite = std::isfinite(c.gain);
  for (double v : c.zeros) finite = finite && std::isfinite(v);
  for (double v : c.poles) finite = finite && std::isfinite(v);
  if (!finite) throw Error("the controller's gain, zeros and poles must be finite");
  const std::size_t n = c.poles.size();
  DifferenceEquation d;
  d.a = poly(c.poles);  // z^n + a1 z^(n-1) + ...: divided by z^n, 1 + a1 z^-1 + ...
  const std::vector<double> num = poly(c.zeros);
  d.b.assign(n + 1, 0);
  // gain prod(z - z_i) is of degree m <= n: divided by z^n it starts at z^-(n-m).
  const std::size_t shift = n - c.zeros.size();
  for (std::size_t i = 0; i < num.size(); ++i) d.b[i + shift] = c.gain * num[i];
  return d;
}

}  // namespace boram
