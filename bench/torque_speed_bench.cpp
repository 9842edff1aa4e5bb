// Torque-speed section: this project's fit (each step's encoder angle fitted
// with the closed-form spin-up, core/torque_speed.hpp) against the paper's
// method (section 6.2: velocity differentiated from the encoder, torque =
// J w_dot + tau_f, one straight line per curve, eq. 26), both against the
// truth of simulated ideal motors, over encoder resolutions and sample rates.
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <vector>

#include "bench.hpp"
#include "core/constants.hpp"
#include "core/error.hpp"
#include "core/torque_speed.hpp"
#include "core/torque_speed_synth.hpp"

namespace boram::bench {
namespace {

IdealMotor paper_motor() {
  IdealMotor m;
  m.torque_constant_Nm_per_A = 0.4199;  // Table 3, 31.37 kHz 33.3 %
  m.resistance_ohm = 119.1;
  m.inertia_kgm2 = 0.00053;  // Table 2
  m.friction_torque_Nm = 0.0019;
  return m;
}

TorqueSpeedRun simulated_run(int cpr, double period_s, const std::vector<double>& duties) {
  IdealMotor m = paper_motor();
  std::vector<SynthStep> steps;
  for (double d : duties) steps.push_back({d, 3.0, 4.0, m});
  SynthTrace t = synthesize_torque_speed(steps, 9.0, period_s, cpr, 1.0, 0.37 * kTwoPi / cpr);
  TorqueSpeedRun r;
  r.source = "sim";
  r.t_s = t.t_s;
  r.duty = t.duty;
  r.encoder_resolution_rad = kTwoPi / cpr;
  for (auto c : t.counts) r.angle_rad.push_back(static_cast<double>(c) * r.encoder_resolution_rad);
  r.supply_V = 9.0;
  return r;
}

// The paper's method for one step: w from differences of the encoder angle,
// w_dot from differences of w (both over +-h samples: h = 1 is the raw
// central difference), torque tau = J w_dot + tau_f, least-squares line
// tau = intercept + slope w over the step, then eq. 26.
MotorConstants paper_method(const TorqueSpeedRun& r, const DutyStep& s, double J, double tau_f,
                            std::size_t h) {
  auto diff = [&](const std::vector<double>& y, std::size_t i) {
    return (y[i + h] - y[i - h]) / (r.t_s[i + h] - r.t_s[i - h]);
  };
  std::vector<double> w_all(r.t_s.size(), 0.0);
  for (std::size_t i = s.first + h; i + h < s.end; ++i) w_all[i] = diff(r.angle_rad, i);
  std::vector<double> w, tau;
  for (std::size_t i = s.first + 2 * h; i + 2 * h < s.end; ++i) {
    w.push_back(w_all[i]);
    tau.push_back(J * diff(w_all, i) + tau_f);
  }
  double n = static_cast<double>(w.size()), sw = 0, st = 0, sww = 0, swt = 0;
  for (std::size_t i = 0; i < w.size(); ++i) {
    sw += w[i];
    st += tau[i];
    sww += w[i] * w[i];
    swt += w[i] * tau[i];
  }
  double slope = (n * swt - sw * st) / (n * sww - sw * sw);
  double intercept = (st - slope * sw) / n;
  return constants_from_line(slope, intercept, s.duty * r.supply_V);
}

struct Errors {
  double K_mean = 0, K_max = 0, R_mean = 0, R_max = 0;
  int failed = 0;
  void add(double K, double R, double n) {
    double eK = std::abs(K / 0.4199 - 1) * 100, eR = std::abs(R / 119.1 - 1) * 100;
    if (!std::isfinite(eK) || !std::isfinite(eR)) {
      ++failed;
      return;
    }
    K_mean += eK / n;
    R_mean += eR / n;
    K_max = std::max(K_max, eK);
    R_max = std::max(R_max, eR);
  }
};

void run(const Options&) {
  const std::vector<double> duties = {0.333, 0.556, 0.778, 1.0};
  const double J = 0.00053, tau_f = 0.0019;
  fmt::print(
      "Ideal motor K = 0.4199 N m/A, R = 119.1 ohm, J = 0.00053 kg m^2, tau_f = 0.0019 N m;\n"
      "steps at duties 0.333, 0.556, 0.778, 1.0 of 9 V, 3 s each from rest; J and tau_f "
      "known exactly.\nErrors of K and R in % of truth over the 4 curves (mean, max); "
      "time per step in microseconds.\nThe paper's method: w and w_dot by central "
      "differences, raw or over +-h samples (h: 20 ms),\ntorque J w_dot + tau_f, one "
      "least-squares line per curve.\n\n");
  fmt::print(
      "| cpr  | rate [Hz] | method                 | K mean % | K max % | R mean % | R max % "
      "| us/step |\n");
  fmt::print(
      "|------|-----------|------------------------|----------|---------|----------|---------"
      "|---------|\n");
  for (int cpr : {64, 128, 256, 1024, 4096}) {
    for (double rate : {50.0, 100.0, 500.0, 1000.0}) {
      TorqueSpeedRun r = simulated_run(cpr, 1 / rate, duties);
      Mechanics mech;
      mech.inertia_kgm2 = J;
      mech.friction_torque_Nm = tau_f;
      Errors fit_err, paper_err, smooth_err;
      auto t0 = std::chrono::steady_clock::now();
      std::string note;
      try {
        TorqueSpeedFit fit = fit_torque_speed(r, mech);
        for (const auto& c : fit.curves) fit_err.add(c.K_Nm_per_A, c.R_ohm, 4);
      } catch (const Error& e) {
        note = e.what();
      }
      auto t1 = std::chrono::steady_clock::now();
      std::vector<DutyStep> steps = find_duty_steps(r.duty);
      for (const DutyStep& s : steps) {
        MotorConstants k = paper_method(r, s, J, tau_f, 1);
        paper_err.add(k.K_Nm_per_A, k.R_ohm, 4);
      }
      auto t2 = std::chrono::steady_clock::now();
      const std::size_t h = std::max<std::size_t>(1, static_cast<std::size_t>(0.02 * rate + 0.5));
      for (const DutyStep& s : steps) {
        MotorConstants k = paper_method(r, s, J, tau_f, h);
        smooth_err.add(k.K_Nm_per_A, k.R_ohm, 4);
      }
      double us_fit = std::chrono::duration<double, std::micro>(t1 - t0).count() / 4;
      double us_paper = std::chrono::duration<double, std::micro>(t2 - t1).count() / 4;
      auto row = [&](const std::string& method, const Errors& e, double us) {
        if (e.failed > 0) {
          fmt::print("| {:>4} | {:>9g} | {:<22} | {} of 4 curves non-finite |\n", cpr, rate, method,
                     e.failed);
          return;
        }
        fmt::print(
            "| {:>4} | {:>9g} | {:<22} | {:>8.3f} | {:>7.3f} | {:>8.3f} | {:>7.3f} | "
            "{:>7.0f} |\n",
            cpr, rate, method, e.K_mean, e.K_max, e.R_mean, e.R_max, us);
      };
      if (note.empty()) {
        row("closed-form angle fit", fit_err, us_fit);
      } else {
        fmt::print("| {:>4} | {:>9g} | closed-form angle fit  | refused: {} |\n", cpr, rate, note);
      }
      row("paper, raw differences", paper_err, us_paper);
      row(fmt::format("paper, +-{} samples", h), smooth_err, us_paper);
    }
  }

  // The joint fit (J, tau_f, K, R from a drop-weight run and one torque-speed log).
  fmt::print(
      "\nJoint fit (J, tau_f, K, R together; drop-weight 0.059 kg on 0.0293 m, 0.5 m drop, "
      "plus the 4 steps; nothing known in advance):\n\n");
  fmt::print("| cpr  | rate [Hz] | J err % | tau_f err % | K err % | R err % | ms |\n");
  fmt::print("|------|-----------|---------|-------------|---------|---------|----|\n");
  for (int cpr : {128, 256, 1024}) {
    for (double rate : {100.0, 500.0}) {
      IdealMotor w = paper_motor();
      w.load_mass_kg = 0.059;
      w.pulley_radius_m = 0.0293;
      SynthTrace d = synthesize_drop_weight(w, 0.5, 1.0, 6.0, 1 / rate, cpr);
      DropWeightRun drop;
      drop.source = "drop";
      drop.t_s = d.t_s;
      drop.counts = d.counts;
      drop.encoder_cpr = cpr;
      drop.load_mass_kg = 0.059;
      drop.pulley_radius_m = 0.0293;
      TorqueSpeedRun r = simulated_run(cpr, 1 / rate, duties);
      auto t0 = std::chrono::steady_clock::now();
      try {
        JointFit f = fit_joint({drop}, {r}, Mechanics{});
        double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                        .count();
        const double truth[4] = {0.00053, 0.0019, 0.4199, 119.1};
        fmt::print("| {:>4} | {:>9g} | {:>7.3f} | {:>11.3f} | {:>7.3f} | {:>7.3f} | {:>4.0f} |\n",
                   cpr, rate, 100 * (f.values(0) / truth[0] - 1),
                   100 * (f.values(1) / truth[1] - 1), 100 * (f.values(2) / truth[2] - 1),
                   100 * (f.values(3) / truth[3] - 1), ms);
      } catch (const Error& e) {
        fmt::print("| {:>4} | {:>9g} | refused: {} |\n", cpr, rate, e.what());
      }
    }
  }
}

SectionRegistration registration("torque-speed",
                                 "K and R: closed-form angle fit vs the paper's differentiated "
                                 "velocity, over encoder resolutions and sample rates",
                                 run);

}  // namespace
}  // namespace boram::bench
