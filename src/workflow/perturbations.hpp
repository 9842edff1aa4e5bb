// The gains against what a real robot has and the design model does not
// (docs/balancing.md, "What a real robot has"): a centre of gravity or an IMU
// off the body's axis, a sloping floor, backlash in the gears, a sagging
// battery, a motor unlike its fit, more latency. Each is checked alone on
// the loop that runs (the firmware's own control step on the host,
// ClosedLoopOptions::firmware, with the plant's sensor noise), over noise
// seeds; and the nonlinear margins: the largest extra latency and the K and
// R scale factors the loop survives, standing and through a scenario.
#pragma once

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "workflow/closed_loop.hpp"

namespace boram::workflow {

enum class PerturbationKind {
  kCgOffset,        // rad: the centre of gravity ahead of the body's axis
  kImuTilt,         // rad: the IMU mounted turned from the body's axis
  kSlope,           // rad: the floor rises ahead
  kBacklash,        // rad: free play between each drive and its wheel
  kSupply,          // V: the battery, against the design's supply_V
  kTorqueConstant,  // factor on the plant's K
  kResistance,      // factor on the plant's R
  kLatency,         // s: on top of the firmware's own sample-to-motor delay
};

struct Perturbation {
  PerturbationKind kind;
  double value;
};

// "CG offset +1 deg", "supply 8.4 V", "K x 0.9", ...
std::string describe(const Perturbation& p);
// "cg_offset_rad", "imu_tilt_rad", "slope_rad", "backlash_rad", "supply_V",
// "K_scale", "R_scale", "extra_latency_s": the JSON names.
const char* key_of(PerturbationKind kind);

// The list a design must stand (docs/balancing.md): CG offset and IMU tilt of
// +-1 degree, a +-1 degree slope, 1 degree of backlash (only for a plant whose
// drives have inertia of their own to play in the gap: `drive_inertia`), the
// supply at the battery's lowest, `supply_min_V` (drive.supply_min_V, by
// default 8.4/9 of the nominal), K and R +-10 %, 20 ms of extra latency.
std::vector<Perturbation> standard_perturbations(double supply_min_V, bool drive_inertia);

// The perturbation put into a plant, its simulation and the loop's options.
void apply(const Perturbation& p, RobotParams& plant, SimulationParams& sim,
           ClosedLoopOptions& options);

// The same, as ranges for the robustness draw (`--robustness N --perturbed`):
// each drawn uniformly, CG offset, IMU tilt and slope within +-1 degree,
// backlash within [0, 1] degree (`drive_inertia`), the supply within
// [`supply_min_V`, `supply_V`], the extra latency within [0, 20] ms. K and R
// are drawn from their files' standard deviations.
struct PerturbationRange {
  PerturbationKind kind;
  double low, high;
};
std::vector<PerturbationRange> perturbation_ranges(double supply_V, double supply_min_V,
                                                   bool drive_inertia);

// Standing still: no reference step, no push, no CG step.
Scenario standing_scenario(double duration_s);

// The setup's controller becomes the firmware's own step (ClosedLoopOptions::
// firmware) with the gains of `design`, the attitude filter's tuning, the
// sensors' constants and the drive's inverse the header of these files
// carries, acting the firmware's measured sample-to-motor delay after each
// sample. `mpu6050`: a build with an MPU-6050 (-DBORAM_IMU_MPU6050), which
// reads the sensor's int16 samples at its own full scales, each one period
// old (core/closed_loop.hpp).
void use_firmware_step(ClosedLoopSetup& setup, const BalanceDesign& design, const ParamSet& params,
                       bool mpu6050 = false);

struct PerturbationOutcome {
  std::string name;  // describe(), or "none" for the scenario's
  std::string key;   // key_of(), or "" for the scenario's
  double value = 0;
  std::size_t runs = 0, stayed_up = 0;
  double worst_max_abs_theta_rad = 0;
  double first_fall_s = std::numeric_limits<double>::quiet_NaN();
  double max_saturation_fraction = 0;
};

struct PerturbationReport {
  double standing_s = 0;
  std::size_t seeds = 0;
  std::vector<PerturbationOutcome> standing;  // one per perturbation
  PerturbationOutcome scenario;               // the unperturbed plant through the scenario
};

// Each of `perturbations` alone, standing `standing_s`, and the unperturbed
// plant through `scenario`, each over noise seeds 1..seeds, on up to
// `threads` threads.
PerturbationReport check_perturbations(const BalanceDesign& design, const ClosedLoopSetup& setup,
                                       const std::vector<Perturbation>& perturbations,
                                       const Scenario& scenario, double standing_s,
                                       std::size_t seeds, unsigned threads);

// What the loop survives, each alone, found by bisection: the largest extra
// latency (to 1 ms, up to 0.5 s) and the smallest and largest factors on the
// plant's K and on its R (to 1 %, within [1/20, 20]). When the loop survives
// the search's bound itself, the bound is what is reported.
struct SurvivedRange {
  double extra_latency_s = 0;
  double K_scale_low = 1, K_scale_high = 1;
  double R_scale_low = 1, R_scale_high = 1;
  bool stands = true;  // the nominal loop survives at all (else all of it is moot)
};

struct NonlinearMargins {
  SurvivedRange standing, scenario;
  double standing_s = 0;
  double scenario_saturation_fraction = 0;  // the nominal run's
};

NonlinearMargins nonlinear_margins(const BalanceDesign& design, const ClosedLoopSetup& setup,
                                   const Scenario& scenario, double standing_s, unsigned threads);

// Above this share of its samples in saturation the loop runs on the
// supply's limit, not on its design: `gains` and `simulate` warn.
inline constexpr double kSaturationWarningShare = 0.05;

}  // namespace boram::workflow
