// Drop-weight identification on ideal closed-form runs (core/drop_weight_synth)
// over encoder resolutions and sample rates: this fit against the seed paper's
// method and against the Cramer-Rao bound of the quantisation noise; and the
// log reader's speed on a one-million-row log.
#include <fmt/format.h>

#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <random>

#include "bench.hpp"
#include "core/constants.hpp"
#include "core/drop_weight.hpp"
#include "core/drop_weight_synth.hpp"
#include "core/error.hpp"
#include "fixtures/drop_weight_synth_log.hpp"
#include "formats/log.hpp"

namespace boram::bench {
namespace {

// The seed paper's method (its section 6.1, Figure 8): velocity by finite
// differences of the encoder angle, w = (theta_{i+1} - theta_i) / (t_{i+1} -
// t_i) at the interval midpoints, and a least-squares straight line through
// the velocity of each phase; its slope is the acceleration. It is given the
// true phase boundaries, trimmed by 5 % of each phase at both ends (generous:
// the paper picked them by eye).
double fd_line_slope(const std::vector<double>& t, const std::vector<double>& theta, double from,
                     double to) {
  double n = 0, st = 0, sw = 0, stt = 0, stw = 0;
  for (std::size_t i = 0; i + 1 < t.size(); ++i) {
    const double tm = 0.5 * (t[i] + t[i + 1]);
    if (tm < from || tm > to) continue;
    const double w = (theta[i + 1] - theta[i]) / (t[i + 1] - t[i]);
    n += 1;
    st += tm;
    sw += w;
    stt += tm * tm;
    stw += tm * w;
  }
  return (n * stw - st * sw) / (n * stt - st * st);
}

struct PaperResult {
  double inertia_kgm2, friction_torque_Nm;
};
PaperResult paper_method(const SyntheticEncoder& enc, const DropWeightTruth& truth,
                         const DropWeightMotion& m) {
  const double q = 2 * kPi / truth.encoder_cpr;
  std::vector<double> theta(enc.t_s.size());
  for (std::size_t i = 0; i < theta.size(); ++i) {
    theta[i] = static_cast<double>(truth.direction * enc.counts[i]) * q;
  }
  const double t0 = truth.release_time_s, td = m.detach_time_s, ts = m.stop_time_s;
  const double a1 = fd_line_slope(enc.t_s, theta, t0 + 0.05 * (td - t0), td - 0.05 * (td - t0));
  const double a2 = fd_line_slope(enc.t_s, theta, td + 0.05 * (ts - td), ts - 0.05 * (ts - td));
  DropWeightTorques t =
      drop_weight_torques(a1, a2, {truth.load_mass_kg, truth.pulley_radius_m, truth.gravity_m_s2});
  return {t.inertia_kgm2, t.friction_torque_Nm};
}

// The Cramer-Rao bound on J when each sample's quantisation error is taken as
// independent, zero-mean, of variance q^2 / 12 (the uniform distribution's),
// and treated as Gaussian: Fisher information F = sum_i g_i g_i^T / sigma^2
// with g_i = d theta(t_i) / d(c, t0, td, a1, a2) of the piecewise model at the
// truth, then var(J) >= dJ^T F^-1 dJ with dJ from eqs. 23-25 (only its a1, a2
// entries are non-zero). Every sample counts, the rest and stopped ones too,
// so this bound is, if anything, optimistic.
double crb_inertia_sd(const SyntheticEncoder& enc, const DropWeightTruth& truth,
                      const DropWeightMotion& m) {
  const double q = 2 * kPi / truth.encoder_cpr;
  DropWeightParams p;
  p << 0, truth.release_time_s, m.detach_time_s, m.accel_rad_s2, m.decel_rad_s2;
  Eigen::Matrix<double, 5, 5> F = Eigen::Matrix<double, 5, 5>::Zero();
  for (double t : enc.t_s) {
    DropWeightParams g;
    drop_weight_angle(t, p, &g);
    F += g * g.transpose();
  }
  F /= q * q / 12;
  const Eigen::Matrix<double, 3, 2> G =
      drop_weight_torques_jacobian(m.accel_rad_s2, m.decel_rad_s2,
                                   {truth.load_mass_kg, truth.pulley_radius_m, truth.gravity_m_s2});
  DropWeightParams dJ = DropWeightParams::Zero();
  dJ(3) = G(1, 0);
  dJ(4) = G(1, 1);
  return std::sqrt(dJ.dot(F.ldlt().solve(dJ)));
}

void drop_weight_table(const Options& o, const std::vector<int>& cprs,
                       const std::vector<double>& edge_errors, int runs_per_cell) {
  const std::vector<double> rates =
      o.quick ? std::vector<double>{100, 1000} : std::vector<double>{100, 300, 1000};
  const int runs = o.quick ? std::min(runs_per_cell, 8) : runs_per_cell;
  DropWeightTruth base;
  base.edge_error_counts = edge_errors;
  if (!edge_errors.empty()) {
    fmt::print("imperfect encoder: edge k misplaced by e(k mod {}) counts, e =",
               edge_errors.size());
    for (double e : edge_errors) fmt::print(" {}", e);
    fmt::print("\n");
  }
  fmt::print(
      "ideal runs: J = {} kg m^2, tau_f = {} N m, m_w = {} kg, r_p = {} m, drop {} m; "
      "{} runs per cell,\nrandom encoder phase, release time (within a sample), drop "
      "length (+-5 %) and direction.\n",
      base.inertia_kgm2, base.friction_torque_Nm, base.load_mass_kg, base.pulley_radius_m,
      base.drop_m, runs);
  fmt::print(
      "errors of J relative to the truth, in percent (bias = mean error, sd = spread, "
      "rmse = both);\n'reported' is the fit's mean reported sd over its actual sd.\n\n");
  fmt::print(
      "{:>5} {:>6} | {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} | {:>9} | {:>9} {:>9} {:>8} | "
      "{:>9} {:>6}\n",
      "cpr", "rate", "fit bias", "fit sd", "fit rmse", "FD bias", "FD sd", "FD rmse", "CRB sd",
      "FD/fit", "sd/CRB", "reported", "tau_f rms", "failed");
  // The variants the design was chosen against (--ablation).
  std::vector<std::pair<std::string, DropWeightOptions>> variants;
  {
    DropWeightOptions v;
    v.cell_likelihood = false;
    variants.emplace_back("stage 1 only (least squares, runs weighted 1/sqrt(k))", v);
    v.collapse_repeated_counts = false;
    variants.emplace_back("plain least squares, no likelihood stage", v);
    v = DropWeightOptions{};
    v.edge_jitter_counts = 0.005;
    variants.emplace_back("likelihood stage, edge jitter 0.005 counts", v);
    v.edge_jitter_counts = 0.1;
    variants.emplace_back("likelihood stage, edge jitter 0.1 counts", v);
  }
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> unit(0, 1);
  for (int cpr : cprs) {
    for (double rate : rates) {
      Stats fit_err, paper_err, crb_var, reported, friction_err;
      std::vector<Stats> variant_err(variants.size());
      int failed = 0;
      for (int k = 0; k < runs; ++k) {
        DropWeightTruth truth = base;
        truth.encoder_cpr = cpr;
        truth.sample_rate_hz = rate;
        truth.encoder_phase = unit(rng);
        truth.release_time_s = 0.5 + unit(rng) / rate;
        truth.drop_m = base.drop_m * (0.95 + 0.1 * unit(rng));
        truth.direction = unit(rng) < 0.5 ? 1 : -1;
        const DropWeightMotion m = ideal_drop_weight_motion(truth);
        const SyntheticEncoder enc = ideal_drop_weight_encoder(truth);
        const double J = truth.inertia_kgm2;
        try {
          const DropWeightFit fit =
              fit_drop_weight({enc.t_s, enc.counts, cpr},
                              {truth.load_mass_kg, truth.pulley_radius_m, truth.gravity_m_s2});
          fit_err.add((fit.inertia_kgm2 - J) / J);
          reported.add(fit.inertia_kgm2_stddev / J);
          friction_err.add((fit.friction_torque_Nm - truth.friction_torque_Nm) /
                           truth.friction_torque_Nm);
        } catch (const Error& e) {
          ++failed;
        }
        for (std::size_t v = 0; o.ablation && v < variants.size(); ++v) {
          try {
            variant_err[v].add(
                (fit_drop_weight({enc.t_s, enc.counts, cpr},
                                 {truth.load_mass_kg, truth.pulley_radius_m, truth.gravity_m_s2},
                                 variants[v].second)
                     .inertia_kgm2 -
                 J) /
                J);
          } catch (const Error&) {
          }
        }
        paper_err.add((paper_method(enc, truth, m).inertia_kgm2 - J) / J);
        const double crb = crb_inertia_sd(enc, truth, m) / J;
        crb_var.add(crb * crb);
      }
      const double crb_sd = std::sqrt(crb_var.mean());
      fmt::print(
          "{:>5} {:>6} | {:>9.4f} {:>9.4f} {:>9.4f} | {:>9.4f} {:>9.4f} {:>9.4f} | {:>9.4f} "
          "| {:>9.1f} {:>9.2f} {:>8.2f} | {:>9.4f} {:>6}\n",
          cpr, rate, 100 * fit_err.mean(), 100 * fit_err.sd(), 100 * fit_err.rms(),
          100 * paper_err.mean(), 100 * paper_err.sd(), 100 * paper_err.rms(), 100 * crb_sd,
          paper_err.rms() / fit_err.rms(), fit_err.sd() / crb_sd, reported.mean() / fit_err.sd(),
          100 * friction_err.rms(), failed);
      for (std::size_t v = 0; o.ablation && v < variants.size(); ++v) {
        fmt::print("{:>14}   {}: bias {:.4f} sd {:.4f} rmse {:.4f}, sd/CRB {:.2f}, fits {}\n", "",
                   variants[v].first, 100 * variant_err[v].mean(), 100 * variant_err[v].sd(),
                   100 * variant_err[v].rms(), variant_err[v].sd() / crb_sd,
                   variant_err[v].x.size());
      }
      std::fflush(stdout);
    }
  }
}

void drop_weight_section(const Options& o) {
  drop_weight_table(o, o.quick ? std::vector<int>{64, 512} : std::vector<int>{64, 128, 512, 2048},
                    {}, o.runs);
  fmt::print("\n");
  drop_weight_table(o, o.quick ? std::vector<int>{128} : std::vector<int>{128, 512},
                    {0.0, 0.15, -0.1, 0.1}, std::max(2, o.runs * 3 / 5));
}

SectionRegistration drop_weight("drop-weight",
                                "J from ideal drop-weight runs: this fit, the paper's method, "
                                "the Cramer-Rao bound",
                                drop_weight_section);

void log_read_section(const Options& o) {
  const std::size_t rows = o.quick ? 100000 : 1000000;
  Log log;
  log.experiment = "free";
  log.encoder_cpr = 128;
  log.set_meta("sample_period_s", "0.002");
  std::mt19937 rng(o.seed);
  std::uniform_int_distribution<int> adc(0, 1023);
  for (std::size_t i = 0; i < rows; ++i) {
    log.t_s.push_back(static_cast<double>(i) * 0.002);
    log.seq.push_back(static_cast<std::int64_t>(i));
    log.enc_left.push_back(static_cast<std::int64_t>(i / 3));
    log.enc_right.push_back(-static_cast<std::int64_t>(i / 5));
    log.duty_left.push_back(0.333);
    log.duty_right.push_back(-0.556);
    log.accel_x.push_back(adc(rng));
    log.accel_y.push_back(adc(rng));
    log.gyro.push_back(adc(rng));
  }
  const std::string path = "/tmp/boram_bench_log_read.csv";
  auto t0 = std::chrono::steady_clock::now();
  write_log(path, log);
  const double write_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  double best = HUGE_VAL, best_cpu = HUGE_VAL;
  std::size_t read_rows = 0;
  for (int k = 0; k < 5; ++k) {
    auto start = std::chrono::steady_clock::now();
    const double cpu_start = cpu_seconds();
    Log back = read_log(path);
    best_cpu = std::min(best_cpu, cpu_seconds() - cpu_start);
    best = std::min(
        best, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    read_rows = back.rows();
  }
  std::FILE* f = std::fopen(path.c_str(), "rb");
  std::fseek(f, 0, SEEK_END);
  const double mb = static_cast<double>(std::ftell(f)) / 1e6;
  std::fclose(f);
  std::remove(path.c_str());
  fmt::print(
      "{} rows x 9 columns, {:.1f} MB: read_log best of 5: {:.3f} s wall, {:.3f} s CPU ({:.1f} M "
      "rows/s, {:.0f} MB/s of CPU time); write_log {:.3f} s wall\n",
      read_rows, mb, best, best_cpu, static_cast<double>(read_rows) / best_cpu / 1e6, mb / best_cpu,
      write_s);
}

SectionRegistration log_read("log-read", "read_log on a one-million-row, nine-column log",
                             log_read_section);

}  // namespace
}  // namespace boram::bench
