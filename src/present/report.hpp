// `boram report`: one self-contained HTML page (inline SVG figures, no
// scripts, no external resources) with every identified value and its
// uncertainty, the gains, the simulation verdict and the files and version
// that produced them. The page is also well-formed XML, so that tests can
// parse it whole.
//
// The page model is generic (sections of paragraphs, tables and figures); the
// section builders below turn each command's result structs into a section.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "core/back_emf.hpp"
#include "core/balance_model.hpp"
#include "core/closed_loop.hpp"
#include "core/cross_checks.hpp"
#include "core/drop_weight.hpp"
#include "core/envelope.hpp"
#include "core/feasibility.hpp"
#include "core/motor_model_fit.hpp"
#include "core/robustness.hpp"
#include "core/swing.hpp"
#include "core/torque_speed.hpp"
#include "core/validation.hpp"
#include "formats/log.hpp"
#include "formats/params.hpp"

namespace boram::report {

struct Table {
  std::string caption;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<bool> numeric;  // per column: right-aligned, tabular figures
};

struct Figure {
  std::string svg;  // gnuplot's SVG, as plot::render returns it
  std::string caption;
};

struct Section {
  std::string id;  // the anchor; letters, digits and '-'
  std::string title;
  std::vector<std::string> paragraphs;  // plain text (escaped on output)
  std::vector<Table> tables;
  std::vector<Figure> figures;
};

struct InputFile {
  std::string path;
  std::string kind;    // "parameters", "log: drop-weight", ...
  std::string detail;  // rows, duration, PWM frequency, ...
  std::string sha256;
  std::uintmax_t bytes = 0;
};

struct Verdict {
  bool present = false;
  bool ok = false;
  std::string text;
};

struct Page {
  std::string title;
  std::string version;       // boram's
  std::string command_line;  // how the page was made
  std::string generated_utc;
  Verdict verdict;  // the simulation's, shown at the top
  std::vector<Section> sections;
  std::vector<InputFile> inputs;
  std::vector<std::string> missing;  // sections not in this page, and why
};

// The whole page.
std::string html(const Page& page);

// Text with &, <, >, " escaped for HTML and XML.
std::string escaped(std::string_view text);

// gnuplot's SVG ready to sit inline in the page: without its XML declaration,
// every id (and every reference to one) prefixed with `prefix`, so that the
// figures of one page do not share ids.
std::string inline_svg(std::string_view svg, const std::string& prefix);

// The unit of a parameter key from its suffix ("motor.inertia_kgm2" ->
// "kg m^2" written with Unicode), empty when it has none.
std::string unit_of_key(std::string_view key);

// Every value of the layered parameter files, with its uncertainty where the
// files give one (KEY_stddev) and the file and line it came from.
Section parameters_section(const ParamSet& params);

// The page's first section (issue 30, item 11): what a person looks at
// first, ahead of the full tables. The identified values that matter (J,
// tau_f, K, R, I, l) as the gains use them, each with its standard deviation
// and how it was measured (the fit whose [provenance.*] table its file holds,
// or given in a file); the validation overlay (`validation_svg`, may be
// empty); the balance trace of the scenario with its envelope (`envelope`,
// may be null); the loop's margins.
Section glance_section(const ParamSet& params, const BalanceDesign& design,
                       const ClosedLoopResult& simulation, const std::string& simulation_svg,
                       const std::string& validation_svg, const Envelope* envelope);

// The balancing model, controllability, the LQR gains and the closed-loop
// poles; `figure_svg` is the gains figure (may be empty).
Section gains_section(const BalanceDesign& design, const std::string& sources,
                      const std::string& figure_svg);

// `boram fit back-emf` on a drop-weight log with the back-emf channel: K
// from the emf against the encoder angle, with its standard deviation.
Section back_emf_section(const BackEmfFit& fit, const std::string& log, const std::string& wheel,
                         double divider_gain, double adc_reference_V);

// `boram fit drop-weight` on one log: J, tau_f and the fit's quantities with
// their standard deviations.
Section drop_weight_section(const DropWeightFit& fit, const std::string& log,
                            const std::string& wheel, const std::string& figure_svg);

// Checks across experiments (core/cross_checks.hpp): each quantity two runs
// measured, both values, how many standard deviations apart, and what a
// disagreement most likely means and which run settles it.
Section cross_checks_section(const std::vector<CrossCheck>& checks);

// `boram fit swing` over the swing logs: I and l with their standard
// deviations, the pendulum's other quantities, each run's window and
// residual, the stopwatch method beside it, and (`effect`, may be null) the
// LQR and margins from the parameter files' I and l against the swing's.
Section swing_section(const SwingFit& fit, const SwingPeriodEstimate& period,
                      const SwingEffect* effect, const std::string& figure_svg);

// `boram fit torque-speed` over the torque-speed logs: every curve's line, K
// and R with standard deviations, the reference curve, and (with two or more
// PWM frequencies) the slope spread per frequency, as `boram compare-pwm`.
struct PwmSpread {
  double pwm_hz = 0;
  std::size_t curves = 0;
  double slope_spread = 0;
  bool recommended = false;
  // The motor model's cross-validated fit % at this frequency (NaN when it
  // could not be cross-validated), how, and why not.
  double validated_fit_percent = std::numeric_limits<double>::quiet_NaN();
  std::string validation_method;
  std::string validation_refused;
};
Section torque_speed_section(const std::vector<TorqueSpeedCurve>& curves, std::size_t reference,
                             const Mechanics& mechanics, const std::string& mechanics_from,
                             const std::vector<PwmSpread>& spreads,
                             const std::vector<Figure>& figures);

// How the PWM comparison recommended: "validated_fit" or "slope_spread", and
// the warnings that say why the spread rule was used.
struct PwmRecommendation {
  std::string recommended_by;
  std::vector<std::string> warnings;
};
// The torque-speed section with the recommendation's rule stated.
Section torque_speed_section(const std::vector<TorqueSpeedCurve>& curves, std::size_t reference,
                             const Mechanics& mechanics, const std::string& mechanics_from,
                             const std::vector<PwmSpread>& spreads,
                             const PwmRecommendation& recommendation,
                             const std::vector<Figure>& figures);

// `boram fit motor` over the torque-speed logs: the chosen drive structure,
// every candidate's BIC, K, R and the drive's values with their standard
// deviations, what the data determine (the identifiability explanation,
// verbatim) and the dead band.
Section motor_model_section(const MotorModelFit& fit, const WheelMechanics& mech,
                            const std::string& logs, const std::string& mechanics_from,
                            const std::vector<std::string>& warnings);

// `boram validate` on the validation logs: per log and pooled, the fit % of
// wheel speed and the residual's whiteness; `figure_svg` is figures::validation.
struct ValidationRow {
  std::string log, wheel;
  SpeedComparison comparison;
};
Section validation_section(const std::string& model_files, const std::string& drive,
                           int half_window, const std::vector<ValidationRow>& rows,
                           const SpeedComparison& pooled, const std::string& figure_svg);

// `boram simulate` with the paper's section 10 scenario.
Section simulation_section(const ClosedLoopResult& result, const std::string& figure_svg);

// `--robustness N`: the plants drawn within the files' error bars and
// tolerances (seed `seed`) through the same scenario under the same gains.
Section robustness_section(const RobustnessResult& result, std::uint64_t seed);

// `--envelope`: the largest single disturbance of each kind the host's loop
// survives (core/envelope.hpp), set against the scenario's own
// centre-of-gravity step or tilt knock `scenario`.
Section envelope_section(const Envelope& envelope, const Scenario& scenario);

// `--feasibility` (docs/feasibility.md): the trajectory-optimisation
// oracle's answer on the plant (`plant` names it), the trajectory followed
// on the plant (may be null), the physical centre-of-gravity limit (may be
// null) beside the closed form and the LQR's envelope bound (may be null),
// and the verdict: which failed (`culprit`) and why.
Section feasibility_section(const FeasibilityResult& oracle, const TrackingResult* tracked,
                            const PhysicalLimit* cg_limit, double stall_cg_limit_rad,
                            const Envelope* envelope, const std::string& plant,
                            const std::string& culprit, const std::string& reason);

// The compiled firmware's run in simavr (`boram-simrig --trace`, the file
// `trace`) beside the host simulation `host` of the same scenario.
Section firmware_section(const TraceSummary& firmware, const ClosedLoopResult& host,
                         const std::string& trace);

// One row of the inputs table for a log.
InputFile log_input(const std::string& path, const Log& log, const std::string& bytes);

}  // namespace boram::report
