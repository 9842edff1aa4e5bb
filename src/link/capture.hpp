// One experiment recorded from the logging firmware (docs/protocol.md) into a
// log (docs/formats.md, logs and experiment files): handshake, configure, start, rows
// written as the sample frames arrive, stop. The file is a valid log at every
// moment: whole rows only, and the counters (frames_lost, frames_corrupt, ...)
// are fixed-width metadata lines patched in place as the run goes.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/servo_loop.hpp"
#include "link/serial_port.hpp"

namespace boram {

// What the firmware is told to do, and what the log records about the set-up.
struct CaptureSetup {
  std::string experiment;  // drop-weight | torque-speed | validation | imu | swing | servo | free
  double sample_rate_hz = 500;
  double duration_s = 0;  // firmware time; 0: until the schedule ends
  double pwm_hz = 31370;  // 31370 or 3921
  std::vector<double> duties;
  double step_s = 0, rest_s = 0;
  std::vector<double> segment_s;  // validation: one duration per duty, no rests
  // Drop-weight: the logger samples A5 (the back-emf divider) in place of A3
  // (BP_OPT_EMF_A5); the log's column is then emf_adc, not gyro.
  bool emf_a5 = false;
  // Servo: the position loop's controller (V/rad) and step; the capture sends
  // it in the firmware's units (core/servo.hpp firmware_servo) and the log
  // records `controller` and the `step_rad` run (whole counts).
  ServoController controller;
  double step_rad = 0;
  // The set-up the log records; never guessed: run_capture refuses a value
  // that is not positive (`boram capture` takes them from its flags, the
  // experiment file or the parameter files).
  int encoder_cpr = 0;
  double supply_V = 0;
  // Copied into the log's metadata after the fixed keys (load_mass_kg, ...).
  std::vector<std::pair<std::string, std::string>> extra_metadata;
  unsigned watchdog_ms = 1000;
  // What to do with a file that already holds something at the log's path
  // (an empty one is simply written): false, refuse it (boram::Error naming
  // it, before anything is sent); true (`capture --force`), move it to the
  // first free `LOG.~N~` (formats/atomic_file.hpp) when the log is opened,
  // after the handshake: a captured log is never lost.
  bool replace_existing = false;
};

// The counters, as defined in docs/firmware.md ("The log") and
// docs/reliability.md: a sample frame that arrives failing its check is
// corrupt; a sample the firmware took (tick below the last row's, or below
// FINISHED's count) that has no row and was not reported skipped is lost.
struct CaptureProgress {
  std::uint64_t samples = 0;         // rows written
  std::uint64_t frames_lost = 0;     // samples taken that never became rows
  std::uint64_t frames_corrupt = 0;  // frames that failed their check
  std::uint64_t frames_skipped = 0;  // samples the firmware could not send (overrun)
  // Sample frames that passed their check but arrived again or after a later
  // sample (a line that repeats or reorders): not rows, t_s must increase.
  std::uint64_t frames_out_of_order = 0;
  double t_s = 0;  // firmware time of the last row
  double wall_s = 0;
};

// How a capture ended, as the log's `end` records it (capture_end_name).
enum class CaptureEnd {
  kDone,           // done: the firmware finished the run
  kInterrupted,    // interrupted: `stop` was set
  kPortLost,       // port-lost: the link went away
  kFirmwareError,  // firmware-error: the firmware reported an error, or sent
                   // samples flagged otherwise than configured
  kSilent,         // silent: no bytes for 3 s
  kFirmwareReset,  // firmware-reset: the firmware reports fewer samples taken
                   // than were received (it restarted)
};
// "done", "interrupted", "port-lost", "firmware-error", "silent",
// "firmware-reset".
const char* capture_end_name(CaptureEnd end);

struct CaptureResult {
  CaptureProgress progress;
  CaptureEnd end = CaptureEnd::kDone;
  std::string firmware;    // "boram-logger 1.0 (atmega168, 16000000 Hz, protocol 2)"
  int firmware_error = 0;  // the firmware's error code, 0 for none
  std::string firmware_error_text;
  // Where the file that was at the log's path went (replace_existing), or empty.
  std::string backup;
};

// Throws boram::Error, before anything is sent, when setup.encoder_cpr or
// setup.supply_V is not positive; naming the link when the firmware does not answer
// within `handshake_s`, answers with another protocol version or refuses the
// configuration; the output file is then not touched. After the start,
// everything ends cleanly (`stop` set, the link gone, a firmware error) with
// the rows received kept.
CaptureResult run_capture(ByteLink& link, const CaptureSetup& setup, const std::string& out_path,
                          const std::atomic<bool>& stop,
                          const std::function<void(const CaptureProgress&)>& progress = {},
                          double handshake_s = 3.0);

// Converts a duty in [-1, 1] to the firmware's -255..255 (rounded).
int duty_to_firmware(double duty);

// A validation schedule in the firmware's samples: segment i spans samples
// round(start_i * rate) .. round(end_i * rate) - 1, so that every boundary is
// within half a sample of the schedule's time (rounding each length alone
// would let the boundaries drift). Throws boram::Error for a segment that
// comes out shorter than one sample or longer than BP_MAX_SEGMENT_TICKS, or
// more segments than BP_MAX_SEGMENTS.
std::vector<std::uint16_t> segment_ticks(const std::vector<double>& segment_s,
                                         double sample_rate_hz);

}  // namespace boram
