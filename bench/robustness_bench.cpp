// Robustness section: `boram simulate --robustness` (workflow/closed_loop.hpp)
// on the paper's robot with a hand-written tolerance on its centre of gravity
// (0.06 m +- 0.02 m) through a 0.3 rad tilt knock, the case where the
// outcome is split. The fraction that stays up is checked against its closed
// form: the outcome is monotonic in the centre of gravity, so it is the
// normal mass below the threshold c* found by bisection on single runs
// (truncated at zero, as the draws are). Timings on one and two threads.
#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include "bench.hpp"
#include "core/balance_model.hpp"
#include "formats/params.hpp"
#include "workflow/closed_loop.hpp"

namespace boram::bench {
namespace {

void run(const Options& options) {
  ParamSet params =
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/robot.toml"});
  params.merge(ParamSet::parse("format = \"boram-params/1\"\n[body]\ncg_distance_m_stddev = 0.02\n",
                               "tolerance.toml"));
  const workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(params, params);
  const BalanceDesign design = design_balance_controller(setup.design_robot, 0.02, LqrWeights{});
  Scenario knock;
  knock.duration_s = 4;
  knock.x_step_m = 0;
  knock.impulse_rad_s = 0;
  knock.theta_step_rad = 0.3;
  knock.theta_step_kind = ThetaStepKind::kTilt;
  knock.theta_step_time_s = 1;
  knock.theta_step_duration_s = 0;  // the paper's jump of the angle (docs/simulation.md)
  const double mu = setup.plant_robot.body_cg_distance_m, sigma = 0.02;
  auto up = [&](double cg_m) {
    RobotParams robot = setup.plant_robot;
    robot.body_cg_distance_m = cg_m;
    return simulate_closed_loop(design, robot, setup.sim, knock, setup.options).stayed_up;
  };
  double lo = 1e-3, hi = mu + 4 * sigma;
  int bisections = 0;
  while (hi - lo > 1e-6) {
    const double mid = 0.5 * (lo + hi);
    (up(mid) ? lo : hi) = mid;
    ++bisections;
  }
  const double c = 0.5 * (lo + hi);
  auto Phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  const double below_zero = Phi(-mu / sigma);
  const double p = (Phi((c - mu) / sigma) - below_zero) / (1 - below_zero);
  fmt::print("threshold c* = {:.5f} m ({} bisections): closed-form fraction up {:.4f}\n\n", c,
             bisections, p);
  fmt::print("{:>7} {:>7} | {:>8} {:>9} | {:>8} {:>8} {:>7}\n", "samples", "threads", "wall s",
             "ms/sample", "up", "minus p", "/ se");
  std::vector<std::size_t> counts = {100, 1000, 4000};
  if (options.quick) counts = {100};
  for (const std::size_t n : counts) {
    for (const unsigned threads : {1u, 2u}) {
      const auto t0 = std::chrono::steady_clock::now();
      const workflow::RobustnessResult r =
          workflow::sample_robustness(design, setup, params, knock, n, options.seed, threads);
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double f = static_cast<double>(r.stayed_up) / static_cast<double>(n);
      const double se = std::sqrt(p * (1 - p) / static_cast<double>(n));
      fmt::print("{:>7} {:>7} | {:>8.2f} {:>9.2f} | {:>8.4f} {:>+8.4f} {:>+7.2f}\n", n, threads,
                 wall, 1000 * wall / static_cast<double>(n), f, f - p, (f - p) / se);
    }
  }
  fmt::print(
      "\nup: the fraction of the sampled plants that stayed up; minus p: against the closed "
      "form; / se: in binomial standard errors sqrt(p (1 - p) / n). The draws depend on the seed "
      "only, so one and two threads give the same fraction.\n");
}

SectionRegistration registration(
    "robustness",
    "simulate --robustness: the fraction of sampled plants that stays up against its closed "
    "form, and the time per sample on one and two threads",
    run);

}  // namespace
}  // namespace boram::bench
