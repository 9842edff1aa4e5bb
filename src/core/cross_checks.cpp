#include "core/cross_checks.hpp"

#include <fmt/format.h>

#include <cmath>

namespace boram {
namespace {

std::string run_name(const DropWeightRunFit& r) {
  return r.wheel.empty()
             ? fmt::format("{} (m_w = {:g} kg)", r.log, r.load_mass_kg)
             : fmt::format("{} ({} wheel, m_w = {:g} kg)", r.log, r.wheel, r.load_mass_kg);
}

CrossCheck compare(const std::string& quantity, const std::string& unit, const DropWeightRunFit& a,
                   double a_value, double a_stddev, const DropWeightRunFit& b, double b_value,
                   double b_stddev) {
  CrossCheck c;
  c.quantity = quantity;
  c.unit = unit;
  c.first_run = run_name(a);
  c.second_run = run_name(b);
  c.first = a_value;
  c.first_stddev = a_stddev;
  c.second = b_value;
  c.second_stddev = b_stddev;
  const double sd = std::hypot(a_stddev, b_stddev);
  c.difference_sigmas = sd > 0 ? std::abs(b_value - a_value) / sd : 0;
  c.agrees = sd > 0 && c.difference_sigmas <= kCrossCheckSigmas;
  const double percent = 100 * (b_value / a_value - 1);
  const bool same_weight = std::abs(a.load_mass_kg - b.load_mass_kg) <= 1e-9 * a.load_mass_kg;
  if (c.agrees) {
    c.message = fmt::format(
        "{} of {} and of {} agree: {:+.2f} %, {:.1f} standard deviations apart{}.", quantity,
        c.first_run, c.second_run, percent, c.difference_sigmas,
        same_weight ? ""
                    : "; nothing in the pull depends on the weight (a gear's efficiency or a "
                      "loss in proportion to the string's tension would not show here: they "
                      "scale J and tau_f alike for every weight)");
    return c;
  }
  if (same_weight) {
    c.message = fmt::format(
        "{} of {} and of {} differ by {:+.2f} %, {:.1f} standard deviations, with the same "
        "weight: the set-up changed between the runs (the string's winding or its height, the "
        "release, a motor's leads plugged in for one of them) or the encoder missed counts. "
        "Settle it: a third run as the first two were meant to be.",
        quantity, c.first_run, c.second_run, percent, c.difference_sigmas);
    return c;
  }
  const bool lighter_larger = (a.load_mass_kg < b.load_mass_kg) == (a_value > b_value);
  c.message = fmt::format(
      "{} of {} and of {} differ by {:+.2f} %, {:.1f} standard deviations: the drop-weight model "
      "(eqs. 23-25) has nothing that depends on the weight, so something in the pull does. "
      "{}Likely: a drag on the string that does not grow with the weight (a pulley's bearing, "
      "the string rubbing on the table's edge: it makes the lighter weight's J and tau_f the "
      "larger), the "
      "string's own mass or its stretch, or a motor whose leads are connected (its clamp diodes "
      "brake the faster, heavier drop harder). A gear's efficiency or a loss in proportion to "
      "the string's tension cannot do this: they scale J and tau_f alike for every weight. "
      "Settle it: let the string run straight down from the rim, with no pulley and no edge, "
      "unplug the motor's leads, and take both runs again; a third weight shows whether {} "
      "moves steadily with the weight.",
      quantity, c.first_run, c.second_run, percent, c.difference_sigmas,
      lighter_larger ? fmt::format("Here the lighter weight's {} is the larger. ", quantity) : "",
      quantity);
  return c;
}

}  // namespace

std::vector<CrossCheck> drop_weight_mass_checks(const std::vector<DropWeightRunFit>& runs) {
  std::vector<CrossCheck> checks;
  for (std::size_t i = 1; i < runs.size(); ++i) {
    std::size_t first = 0;
    while (runs[first].wheel != runs[i].wheel) ++first;  // stops at i at the latest
    if (first == i) continue;                            // this wheel's first run
    const DropWeightRunFit &a = runs[first], &b = runs[i];
    checks.push_back(compare("J", "kg m^2", a, a.fit.inertia_kgm2, a.fit.inertia_kgm2_stddev, b,
                             b.fit.inertia_kgm2, b.fit.inertia_kgm2_stddev));
    checks.push_back(compare("tau_f", "N m", a, a.fit.friction_torque_Nm,
                             a.fit.friction_torque_Nm_stddev, b, b.fit.friction_torque_Nm,
                             b.fit.friction_torque_Nm_stddev));
  }
  return checks;
}

}  // namespace boram
