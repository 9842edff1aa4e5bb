// The servo check (docs/servo.md): the paper's two position servos run by
// the firmware's loop (onboard/boram_servo.c) on the bundled hardware model,
// then `boram servo --compare`'s comparison (workflow::compare_servo)
// against the hardware's own files, the paper's values and the linear
// model. And the same on hardware whose K, R, J and tau_f each differ from
// the files by a random few percent (a model about as good as a fit gives):
// how far the fit of a nearly true model falls from 100 % (where friction
// stops the wheel moves by a count), how often the warning fires, and how
// the fit separates a nearly true model from wrong ones; and what a
// comparison and a design cost.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "bench.hpp"
#include "core/servo.hpp"
#include "core/synth.hpp"
#include "formats/experiment.hpp"
#include "formats/params.hpp"
#include "formats/simulation_params.hpp"
#include "formats/synth_output.hpp"
#include "workflow/closed_loop.hpp"
#include "workflow/servo.hpp"

namespace boram::bench {
namespace {

void run_servo(const Options& o) {
  const std::string data = std::string(BORAM_SOURCE_DIR) + "/datasets/boram-paper/";
  const ParamSet hardware = ParamSet::load({data + "sim-hardware.toml"});
  const ParamSet paper = ParamSet::load({data + "robot.toml"});
  const RobotParams robot = robot_params(hardware);
  const SimulationParams sim = simulation_params(hardware);
  const int runs = o.quick ? 3 : std::min(o.runs, 40);
  fmt::print(
      "Servo check: the paper's P = 2 and sisotool servos (pi/2 step, ts 0.02 s) run by the\n"
      "firmware's loop on the bundled hardware model (sim-hardware.toml: the switching L293D,\n"
      "1 V drop, 128 counts, 20 us sample jitter), compared by boram servo --compare against\n"
      "three models; then on {} plants each whose K, R, J and tau_f differ from the files by\n"
      "a normal sigma (the files are then a model that far off). fit: the encoder angle's\n"
      "normalised fit, per wheel; RMS in encoder counts; warned: the runs whose comparison\n"
      "warns (fit < {:g} % and RMS above one count).\n\n",
      runs, kServoFitWarnPercent);
  fmt::print("{:>9} | {:>28} | {:>8} {:>8} {:>8} | {:>8} | {:>7} | {:>10}\n", "servo", "model",
             "fit min", "fit med", "fit max", "RMS max", "warned", "CPU ms/cmp");
  struct Model {
    const char* name;
    const ParamSet* params;
    bool linear;
    double sigma;  // of the plant's relative error
  };
  const Model models[] = {{"hardware's own files", &hardware, false, 0},
                          {"hardware's files, linear", &hardware, true, 0},
                          {"paper's values (robot.toml)", &paper, false, 0},
                          {"files 1 % off (sigma)", &hardware, false, 0.01},
                          {"files 3 % off (sigma)", &hardware, false, 0.03},
                          {"files 10 % off (sigma)", &hardware, false, 0.10}};
  for (const char* experiment : {"servo-p2", "servo-sisotool"}) {
    const Experiment e =
        read_experiment(std::string(BORAM_SOURCE_DIR) + "/experiments/" + experiment + ".toml");
    for (const Model& m : models) {
      std::mt19937_64 rng(o.seed);
      std::normal_distribution<double> normal(0, 1);
      std::vector<double> fits;
      double rms_max = 0, cpu = 0;
      int warned = 0;
      const int n = m.sigma > 0 ? runs : 1;  // the others do not change with the seed
      for (int k = 0; k < n; ++k) {
        RobotParams plant = robot;
        auto off = [&](double& v) { v *= std::max(0.5, 1 + m.sigma * normal(rng)); };
        off(plant.torque_constant_Nm_per_A);
        off(plant.resistance_ohm);
        off(plant.motor_inertia_kgm2);
        off(plant.friction_torque_Nm);
        const SynthRun run = synthesize(plant, sim, e.spec, o.seed + static_cast<unsigned>(k));
        Log log = synth_log(run, e.spec, plant, sim, {experiment, "sim-hardware.toml"});
        log.path = experiment;
        const double t0 = cpu_seconds();
        const workflow::ServoComparison c = workflow::compare_servo(log, *m.params, m.linear);
        cpu += cpu_seconds() - t0;
        bool warns = false;
        for (const ServoWheelComparison& w : c.wheels) {
          if (std::isfinite(w.fit_percent)) fits.push_back(w.fit_percent);
          rms_max = std::max(rms_max, w.rms_error_rad / (2 * kPi / c.run.encoder_cpr));
        }
        for (const std::string& w : c.warnings) {
          warns = warns || w.find("does not predict") != std::string::npos;
        }
        warned += warns ? 1 : 0;
      }
      std::sort(fits.begin(), fits.end());
      if (fits.empty()) fits.push_back(std::nan(""));
      fmt::print("{:>9} | {:>28} | {:8.1f} {:8.1f} {:8.1f} | {:8.2f} | {:3d}/{:<3d} | {:10.1f}\n",
                 experiment + 6, m.name, fits.front(), fits[fits.size() / 2], fits.back(), rms_max,
                 warned, n, 1e3 * cpu / n);
    }
  }
  // The design's cost, on the paper's motor (docs/servo.md).
  const workflow::ClosedLoopSetup setup = workflow::closed_loop_setup(paper, paper);
  const double t0 = cpu_seconds();
  const ServoDesign d =
      design_servo(setup.plant_robot, setup.sim, ServoSpec{10, 1}, ServoOptions{});
  fmt::print(
      "\nDesign (--design overshoot=10,settling=1, robot.toml): {} simulations in {:.1f} s of CPU; "
      "{} ({:.2f} % overshoot, settling {:.3f} s)\n",
      d.evaluations, cpu_seconds() - t0, d.meets ? "meets the spec" : "misses the spec",
      d.response.overshoot_percent, d.response.settling_time_s);
}

SectionRegistration reg("servo", "the position servo's check: fit of true and wrong models",
                        run_servo);

}  // namespace
}  // namespace boram::bench
