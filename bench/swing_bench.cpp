// The swing test (core/swing.hpp, docs/swing.md) over noise seeds: the body's
// I and l from a simulated pair of swings (the plain body and 0.1 kg at
// 0.1 m) on the bundled hardware model's sensors, against the truth, against
// the stopwatch method (zero-crossing periods and the small-angle pendulum)
// and against the bound the sensors set (the Cramer-Rao bound of white
// quantisation and gyro noise: the fit's covariance before its correlation
// inflation).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <random>

#include "bench.hpp"
#include "core/synth.hpp"
#include "formats/experiment.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "formats/synth_output.hpp"
#include "workflow/swing.hpp"

namespace boram::bench {
namespace {

Log make_log(const RobotParams& robot, const SimulationParams& sim, const std::string& experiment,
             double deflection_rad, std::uint64_t seed) {
  Experiment e =
      read_experiment(std::string(BORAM_SOURCE_DIR) + "/experiments/" + experiment + ".toml");
  e.spec.deflection_rad = deflection_rad;
  const SynthRun run = synthesize(robot, sim, e.spec, seed);
  Log log = synth_log(run, e.spec, robot, sim, {experiment, "sim-hardware.toml"});
  log.path = experiment;
  return log;
}

void run_swing(const Options& o) {
  const ParamSet params =
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/sim-hardware.toml"});
  const RobotParams robot = robot_params(params);
  const SimulationParams sim = simulation_params(params);
  const double I = robot.body_inertia_kgm2, l = robot.body_cg_distance_m;
  const int runs = o.quick ? 4 : std::min(o.runs, 30);
  fmt::print(
      "Swing test: I and l from the plain body and the body with 0.1 kg at 0.1 m, on the\n"
      "bundled hardware model (sim-hardware.toml: 128 counts, gyro noise 0.005 V, bias and\n"
      "drift, 20 us sample jitter), 15 s at 500 Hz each, {} noise seeds per row, each with\n"
      "its own deflection (+-5 %) and encoder phase.\n"
      "Truth: I = {} kg m^2, l = {} m. Errors and spreads in percent of the truth;\n"
      "CRB: the fit's covariance without its correlation inflation (white noise).\n\n",
      runs, I, l);
  fmt::print(
      "{:>10} | {:>9} {:>9} {:>9} {:>9} {:>6} | {:>9} {:>9} {:>9} {:>6} | {:>9} {:>9} | {:>8}\n",
      "deflection", "I err %", "I sd %", "I rep %", "I CRB %", "sd/CRB", "l err %", "l sd %",
      "l CRB %", "sd/CRB", "stopw. I", "stopw. l", "CPU s");
  for (double deflection : {0.3, 0.6, 0.8, 1.2}) {
    Stats di, dl, ri, ci, cl, pi, pl, cpu;
    std::mt19937_64 rng(o.seed);
    std::uniform_real_distribution<double> u(0, 1);
    for (int k = 0; k < runs; ++k) {
      const std::uint64_t seed = o.seed + static_cast<std::uint64_t>(k);
      // Each run its own hand: the deflection within +-5 %, and where the
      // encoders' edges fall (the phase of the quantiser).
      SimulationParams s = sim;
      s.sensors.encoder_phase = u(rng);
      const double d1 = deflection * (0.95 + 0.1 * u(rng)), d2 = deflection * (0.95 + 0.1 * u(rng));
      const std::vector<Log> logs = {make_log(robot, s, "swing", d1, seed),
                                     make_log(robot, s, "swing-added", d2, seed + 1000)};
      const double t0 = cpu_seconds();
      try {
        const workflow::SwingAnalysis a = workflow::analyse_swing(logs, params);
        cpu.add(cpu_seconds() - t0);
        const SwingFit& f = a.fit;
        const double white = std::sqrt((1 - f.residual_lag1_autocorrelation) /
                                       (1 + f.residual_lag1_autocorrelation));
        di.add(100 * (f.inertia_kgm2 - I) / I);
        dl.add(100 * (f.cg_distance_m - l) / l);
        ri.add(100 * f.inertia_kgm2_stddev / I);
        ci.add(100 * f.inertia_kgm2_stddev * white / I);
        cl.add(100 * f.cg_distance_m_stddev * white / l);
        pi.add(100 * (a.period.inertia_kgm2 - I) / I);
        pl.add(100 * (a.period.cg_distance_m - l) / l);
      } catch (const std::exception& e) {
        fmt::print("  seed {}: {}\n", seed, e.what());
      }
    }
    fmt::print(
        "{:>8.1f}   | {:>+9.3f} {:>9.3f} {:>9.3f} {:>9.3f} {:>6.2f} | {:>+9.3f} {:>9.3f} {:>9.3f} "
        "{:>6.2f} | {:>+9.2f} {:>+9.2f} | {:>8.2f} | max |err| I {:.3f} l {:.3f}\n",
        deflection, di.mean(), di.sd(), ri.mean(), ci.mean(), di.sd() / ci.mean(), dl.mean(),
        dl.sd(), cl.mean(), dl.sd() / cl.mean(), pi.mean(), pl.mean(), cpu.mean(), di.max_abs(),
        dl.max_abs());
  }
  fmt::print(
      "\nI err, l err: mean error over the seeds; sd: their spread; rep: the mean reported "
      "standard deviation;\nstopw.: the stopwatch method's mean error (the same zero "
      "crossings, the small-angle period).\n");
}

SectionRegistration reg("swing", "body inertia and centre of gravity from swing tests", run_swing);

}  // namespace
}  // namespace boram::bench
