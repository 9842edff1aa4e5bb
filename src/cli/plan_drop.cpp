// boram plan-drop --params P...: before a drop-weight run, how fast the wheel
// will turn at the detach (eqs. 23-24) and whether its back-emf then exceeds
// the clamp voltage of a connected driver (core/drop_weight.hpp,
// plan_drop_weight). The math is in core; this file reads and prints.
#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/command.hpp"
#include "cli/json_out.hpp"
#include "cli/paths.hpp"
#include "cli/ranges.hpp"
#include "core/drop_weight.hpp"
#include "core/error.hpp"
#include "formats/params.hpp"

namespace boram::cli {
namespace plan_drop_cmd {

// The bundled experiment (experiments/drop-weight.toml, the paper's Table 2
// apparatus).
constexpr double kDefaultDrop_m = 0.5;
constexpr double kDefaultMass_kg = kPaperRigLoadMass_kg;
constexpr double kDefaultPulleyRadius_m = kPaperRigPulleyRadius_m;

struct PlanDropOptions {
  std::vector<std::string> params;
  double drop_m = kDefaultDrop_m;
  double mass_kg = kDefaultMass_kg;
  double pulley_radius_m = kDefaultPulleyRadius_m;
  double diode_drop_V = 0.7;
  bool json = false;
};

void check_flag(double v, const char* flag, bool allow_zero) {
  if (!(std::isfinite(v) && (v > 0 || (allow_zero && v == 0)))) {
    throw Error(
        fmt::format("{} {}: must be {}", flag, v, allow_zero ? "non-negative" : "positive"));
  }
}

int run(const PlanDropOptions& o) {
  check_flag(o.drop_m, "--drop-m", false);
  check_flag(o.mass_kg, "--mass-kg", false);
  check_flag(o.pulley_radius_m, "--pulley-radius-m", false);
  check_flag(o.diode_drop_V, "--diode-drop-V", true);
  const ParamSet params = ParamSet::load(o.params);
  print_warnings(params.warnings());
  DropWeightPlanInput in;
  in.inertia_kgm2 = params.number("motor.inertia_kgm2");
  in.friction_torque_Nm = params.number("motor.friction_torque_Nm");
  in.torque_constant_Nm_per_A = params.number("motor.torque_constant_Nm_per_A");
  in.supply_V = params.number("drive.supply_V");
  in.diode_drop_V = o.diode_drop_V;
  in.drop_m = o.drop_m;
  in.setup.load_mass_kg = o.mass_kg;
  in.setup.pulley_radius_m = o.pulley_radius_m;
  in.setup.gravity_m_s2 = gravity_m_s2(params);
  const DropWeightPlan plan = plan_drop_weight(in);

  if (o.json) {
    nlohmann::json j;
    j["drop_m"] = in.drop_m;
    j["load_mass_kg"] = in.setup.load_mass_kg;
    j["pulley_radius_m"] = in.setup.pulley_radius_m;
    j["gravity_m_s2"] = in.setup.gravity_m_s2;
    j["J_kgm2"] = in.inertia_kgm2;
    j["tau_f_Nm"] = in.friction_torque_Nm;
    j["K_Nm_per_A"] = in.torque_constant_Nm_per_A;
    j["supply_V"] = in.supply_V;
    j["diode_drop_V"] = in.diode_drop_V;
    j["accel_rad_s2"] = plan.accel_rad_s2;
    j["detach_rate_rad_s"] = plan.detach_rate_rad_s;
    j["back_emf_V"] = plan.back_emf_V;
    j["clamp_V"] = plan.clamp_V;
    j["clamp_rate_rad_s"] = plan.clamp_rate_rad_s;
    j["max_drop_m"] = plan.max_drop_m;
    // JSON has no infinity: null when every mass stays below the clamp.
    j["max_mass_kg"] =
        plan.max_mass_unbounded ? nlohmann::json() : nlohmann::json(plan.max_mass_kg);
    j["leads_must_be_unplugged"] = plan.leads_must_be_unplugged;
    print_json(j);
    return 0;
  }
  fmt::print("Drop-weight plan: m_w = {} kg on r_p = {} m, drop D = {} m (parameters: {})\n",
             in.setup.load_mass_kg, in.setup.pulley_radius_m, in.drop_m, params.files());
  fmt::print(
      "  acceleration while the weight pulls  a1 = (m g r_p - tau_f) / (J + m r_p^2) = "
      "{:.4g} rad/s^2\n",
      plan.accel_rad_s2);
  fmt::print("  rate at the detach                   w = sqrt(2 a1 D / r_p) = {:.4g} rad/s\n",
             plan.detach_rate_rad_s);
  fmt::print("  back-emf there                       K w = {:.4g} V\n", plan.back_emf_V);
  fmt::print(
      "  clamp voltage of the driver          supply + 2 V_diode = {:.4g} V (reached at "
      "{:.4g} rad/s)\n",
      plan.clamp_V, plan.clamp_rate_rad_s);
  fmt::print("  largest drop below the clamp         {:.4g} m with this weight\n", plan.max_drop_m);
  if (plan.max_mass_unbounded) {
    fmt::print("  largest weight below the clamp       any, with this drop\n");
  } else {
    fmt::print("  largest weight below the clamp       {:.4g} kg with this drop\n",
               plan.max_mass_kg);
  }
  if (plan.leads_must_be_unplugged) {
    fmt::print(
        "\nUNPLUG THE MOTOR LEADS: K w = {:.3g} V exceeds {:.3g} V, so with the leads on the "
        "driver its clamp diodes conduct above {:.3g} rad/s and brake the wheel (J and tau_f "
        "come out biased). Unplug them, or drop at most {:.3g} m.\n",
        plan.back_emf_V, plan.clamp_V, plan.clamp_rate_rad_s, plan.max_drop_m);
  } else {
    fmt::print(
        "\nThe motor leads may stay connected: K w = {:.3g} V stays below {:.3g} V, so the "
        "clamp diodes never conduct (unplugging them is still the safest).\n",
        plan.back_emf_V, plan.clamp_V);
  }
  return 0;
}

void setup(CLI::App& root, int& exit_code) {
  auto opts = std::make_shared<PlanDropOptions>();
  CLI::App* sub = root.add_subcommand(
      "plan-drop",
      "Plan a drop-weight run: the wheel's rate at the detach (eqs. 23-24) against the "
      "clamp voltage of the driver, and whether the motor leads must be unplugged");
  reads_files(
      sub->add_option("--params", opts->params,
                      "Parameter files (layered in order): motor.inertia_kgm2, "
                      "motor.friction_torque_Nm, motor.torque_constant_Nm_per_A, drive.supply_V")
          ->required());
  sub->add_option("--drop-m", opts->drop_m,
                  "How far the weight falls before the string leaves the rim, in m")
      ->capture_default_str()
      ->check(plausible("load.drop_m"));
  sub->add_option("--mass-kg", opts->mass_kg, "The hanging weight's mass, in kg")
      ->capture_default_str()
      ->check(plausible("load.mass_kg"));
  sub->add_option("--pulley-radius-m", opts->pulley_radius_m,
                  "The radius of the rim the string is wound on, in m")
      ->capture_default_str()
      ->check(plausible("load.pulley_radius_m"));
  sub->add_option("--diode-drop-V", opts->diode_drop_V,
                  "The forward drop of each of the driver's clamp diodes, in V")
      ->capture_default_str()
      ->check(plausible("drive.diode_drop_V"));
  sub->add_flag("--json", opts->json, "Print one JSON object on stdout");
  set_run(sub, exit_code, [opts] { return run(*opts); });
}

Registration registration(25, setup);

}  // namespace plan_drop_cmd
}  // namespace boram::cli
