#include "io/drop_weight_synth_log.hpp"

#include <fmt/format.h>

namespace boram {

Log ideal_drop_weight_log(const DropWeightTruth& truth, bool right_wheel) {
  SyntheticEncoder enc = ideal_drop_weight_encoder(truth);
  Log log;
  log.path = "<ideal drop-weight>";
  log.experiment = "drop-weight";
  log.encoder_cpr = truth.encoder_cpr;
  log.set_meta("sample_period_s", fmt::format("{}", 1 / truth.sample_rate_hz));
  log.set_meta("load_mass_kg", fmt::format("{}", truth.load_mass_kg));
  log.set_meta("pulley_radius_m", fmt::format("{}", truth.pulley_radius_m));
  log.set_meta("generator", "ideal closed-form drop-weight (core/drop_weight_synth)");
  log.set_meta("truth_inertia_kgm2", fmt::format("{}", truth.inertia_kgm2));
  log.set_meta("truth_friction_torque_Nm", fmt::format("{}", truth.friction_torque_Nm));
  const std::size_t n = enc.t_s.size();
  log.t_s = std::move(enc.t_s);
  log.seq.resize(n);
  for (std::size_t i = 0; i < n; ++i) log.seq[i] = static_cast<std::int64_t>(i);
  std::vector<std::int64_t> still(n, 0);
  log.enc_left = right_wheel ? still : enc.counts;
  log.enc_right = right_wheel ? enc.counts : still;
  log.duty_left.assign(n, 0.0);
  log.duty_right.assign(n, 0.0);
  return log;
}

}  // namespace boram
