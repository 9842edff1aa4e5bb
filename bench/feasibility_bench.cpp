// The feasibility oracle (core/feasibility.hpp, docs/feasibility.md) on the
// bundled hardware model: each disturbance's answer, the Ceres iterations and
// the solve time, at two knot spacings, and the bisection of the physical
// centre-of-gravity limit.
#include <fmt/format.h>

#include <string>
#include <vector>

#include "bench.hpp"
#include "core/feasibility.hpp"
#include "formats/params.hpp"
#include "workflow/closed_loop.hpp"

namespace boram::bench {
namespace {

void run_feasibility(const Options& o) {
  const ParamSet set =
      ParamSet::load({std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/sim-hardware.toml"});
  const workflow::ClosedLoopSetup hw = workflow::closed_loop_setup(set, set);
  const FeasibilityPlant plant = feasibility_plant(hw.plant_robot, hw.sim);
  fmt::print(
      "Feasibility oracle on sim-hardware.toml (u within [-{}, {}] V): each disturbance alone,\n"
      "from standing still, 1 s into an 8 s run (the envelope's contract: a 7 s horizon).\n"
      "CPU s: this process's CPU time for the solve (both starts and phases); Ceres s: Ceres'\n"
      "own total. Defect: the largest, in m, rad, m/s, rad/s.\n\n",
      plant.max_backward_V, plant.max_forward_V);
  fmt::print("{:>14} {:>7} | {:>9} {:>7} {:>6} {:>6} {:>8} {:>8} {:>9} {:>8}\n", "disturbance",
             "size", "interval", "knots", "starts", "iter", "CPU s", "Ceres s", "defect", "status");
  struct Row {
    EnvelopeKind kind;
    const char* name;
    double size;
  };
  std::vector<Row> rows = {
      {EnvelopeKind::kCgShift, "CG shift rad", 0.05}, {EnvelopeKind::kCgShift, "CG shift rad", 0.1},
      {EnvelopeKind::kCgShift, "CG shift rad", 0.14}, {EnvelopeKind::kCgShift, "CG shift rad", 0.3},
      {EnvelopeKind::kTilt, "tilt rad", 0.2},         {EnvelopeKind::kPush, "push rad/s", 1.0}};
  if (o.quick) rows.resize(2);
  for (double interval : {0.02, 0.01}) {
    if (o.quick && interval < 0.02) break;
    for (const Row& r : rows) {
      FeasibilityOptions fo;
      fo.interval_s = interval;
      const double t0 = cpu_seconds();
      const FeasibilityResult f =
          solve_feasibility(plant, envelope_scenario(r.kind, r.size), {0, 0, 0, 0}, fo);
      const double cpu = cpu_seconds() - t0;
      fmt::print("{:>14} {:>7.3g} | {:>9} {:>7} {:>6} {:>6} {:>8.2f} {:>8.2f} {:>9.2g} {:>8}\n",
                 r.name, r.size, interval, f.state.size(), f.starts, f.iterations, cpu,
                 f.solve_time_s, f.max_defect, to_string(f.status));
    }
  }
  if (o.quick) return;
  fmt::print("\nPhysical limit (bisection to 2 %, 0.02 s knots):\n");
  fmt::print("{:>14} | {:>10} {:>14} {:>12} {:>6} {:>8}\n", "disturbance", "largest ok",
             "smallest not", "upper is", "solves", "CPU s");
  for (const Row& r :
       {Row{EnvelopeKind::kCgShift, "CG shift rad", 0}, Row{EnvelopeKind::kTilt, "tilt rad", 0},
        Row{EnvelopeKind::kPush, "push rad/s", 0}}) {
    const double t0 = cpu_seconds();
    const PhysicalLimit l = find_physical_limit(plant, r.kind);
    fmt::print("{:>14} | {:>10.4g} {:>14.4g} {:>12} {:>6} {:>8.1f}\n", r.name, l.largest_feasible,
               l.smallest_not_feasible,
               l.capped ? "capped" : (l.upper_infeasible ? "infeasible" : "undetermined"), l.solves,
               cpu_seconds() - t0);
  }
  fmt::print("closed-form stall bound (CG, necessary only): {:.4g} rad\n",
             stall_cg_limit_rad(plant));
}

SectionRegistration reg("feasibility", "the trajectory-optimisation oracle: answers, solve times",
                        run_feasibility);

}  // namespace
}  // namespace boram::bench
