// Which of the three failed when the balancing loop falls: the controller,
// the model, or the hardware's physical limit (issue 19, item 6;
// docs/feasibility.md). `boram simulate --feasibility`, `boram report` and
// scripts/run-paper.sh give the same verdict through this one function.
#pragma once

#include <optional>
#include <string>

#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "core/envelope.hpp"
#include "core/feasibility.hpp"
#include "formats/params.hpp"
#include "workflow/closed_loop.hpp"

namespace boram::workflow {

enum class Culprit {
  kSurvived,       // the designed loop stayed up on the plant
  kController,     // the scenario is feasible on the plant, the designed loop falls
  kModel,          // gains from the plant's own values survive, those from the design's fall
  kPhysicalLimit,  // no input within the drive's limit keeps the plant up (the oracle)
  kUndetermined,   // the loop falls and the oracle could not decide
};
std::string to_string(Culprit c);

struct FeasibilityRequest {
  FeasibilityOptions oracle;  // the oracle's defaults (core/feasibility.hpp)
  // Also bisect the largest centre-of-gravity shift any bounded input
  // survives (find_physical_limit, the envelope's contract).
  bool physical_limit = true;
  // The plant's values are the truth (`simulate --plant` on a simulated
  // robot): the model can be judged. Without it the plant is the design's
  // own model and the verdict says what it can.
  bool truth_known = false;
};

struct FeasibilityVerdict {
  Culprit culprit = Culprit::kUndetermined;
  std::string reason;
  bool truth_known = false;
  bool stayed_up = true;  // the designed loop on the plant
  double fall_time_s = 0;
  // The oracle on the plant from the designed loop's state at the scenario's
  // theta step (standing still when the loop was down by then).
  FeasibilityResult oracle;
  std::array<double, 4> oracle_start{};
  bool start_from_loop = false;  // the start is the loop's state (else standing still)
  // Gains designed from the plant's values, on the plant (truth known only).
  std::optional<bool> true_design_stayed_up;
  // The designed loop on its own design model.
  std::optional<bool> design_model_stayed_up;
  // A feasible trajectory followed on the plant itself (its switching drive
  // and all): feedforward plus the LQR designed on the plant's values at the
  // oracle's interval (track_on_plant).
  std::optional<TrackingResult> tracked;
  std::optional<PhysicalLimit> cg_limit;  // rad
  double stall_cg_limit_rad = 0;          // the closed-form necessary bound
};

// Runs the designed loop on the plant (or takes `designed_run`, already run
// through `scenario` by the caller), the oracle, and the checks the verdict
// needs. `weights` and `design.ts_s` design the true gains. Throws
// boram::Error for unusable options.
FeasibilityVerdict judge_feasibility(const BalanceDesign& design, const LqrWeights& weights,
                                     const ParamSet& params, const ParamSet& plant_set,
                                     const ClosedLoopSetup& setup, const Scenario& scenario,
                                     const ClosedLoopResult& designed_run,
                                     const FeasibilityRequest& request);

}  // namespace boram::workflow
