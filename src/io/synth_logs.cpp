#include "io/synth_logs.hpp"

#include <fmt/format.h>

namespace boram {

Log synthetic_log(const SynthTrace& trace, const std::string& experiment, int encoder_cpr,
                  double sample_period_s,
                  const std::vector<std::pair<std::string, std::string>>& extra,
                  const std::string& wheel) {
  Log log;
  log.path = "<synthetic>";
  log.experiment = experiment;
  log.encoder_cpr = encoder_cpr;
  log.set_meta("format", std::string(kLogFormat));
  log.set_meta("experiment", experiment);
  log.set_meta("encoder_cpr", fmt::format("{}", encoder_cpr));
  log.set_meta("sample_period_s", fmt::format("{}", sample_period_s));
  for (const auto& [k, v] : extra) log.set_meta(k, v);
  log.t_s = trace.t_s;
  for (std::size_t i = 0; i < trace.t_s.size(); ++i)
    log.seq.push_back(static_cast<std::int64_t>(i));
  (wheel == "left" ? log.enc_left : log.enc_right) = trace.counts;
  (wheel == "left" ? log.duty_left : log.duty_right) = trace.duty;
  return log;
}

}  // namespace boram
