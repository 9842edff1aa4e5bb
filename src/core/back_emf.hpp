// The motor's torque constant K measured directly: the back-emf of a wheel
// turned by the drop weight, its motor leads off the driver and across a
// divider into A5 (docs/drop-weight.md, "Measuring K from the back-emf").
// With no current, the motor's terminal voltage is its back-emf e = K w_enc
// (the paper's eq. 4 with K in V s/rad = N m/A); that breaks the scaling
// symmetry (K, R, L, V) -> (cK, c^2 R, c^2 L, cV) that leaves encoder-only
// runs unable to separate K from R. Pure computation.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace boram {

struct BackEmfData {
  std::vector<double> t_s;           // strictly increasing
  std::vector<std::int64_t> counts;  // the measured wheel's cumulative encoder counts
  std::vector<double> adc;           // A5's 10-bit counts, one per row
  int encoder_cpr = 0;               // counts per wheel revolution
  double adc_reference_V = 5;        // the ADC's full scale (AVcc)
  double divider_gain = 0;           // g = R2 / (R1 + R2), in (0, 1)
  double divider_gain_stddev = 0;    // g's own uncertainty (resistor tolerance)
};

struct BackEmfFit {
  double K_Nm_per_A = 0;
  double K_Nm_per_A_stddev = 0;      // residuals (inflated for correlation) and g's tolerance
  double K_Nm_per_A_stddev_fit = 0;  // the residuals' part alone
  double a5_zero_emf_V = 0;          // A5 at zero emf: V_bias R1/(R1+R2) (estimated)
  double bias_source_V = 0;          // the bias end of R2 implied by it: a5_zero_emf_V / (1 - g)
  double filter_tau_s = 0;           // the RC low-pass plus the ADC's sampling delay (estimated)
  double rmse_V_s = 0;               // RMS residual of the integral equation, emf volt-seconds
  double residual_lag1_correlation = 0;
  double variance_inflation = 1;  // (1 + rho) / (1 - rho), at least 1
  double a5_noise_V = 0;          // A5's per-sample noise and quantisation (estimated)
  double peak_emf_V = 0;          // the largest |e| seen
  bool reversed = false;          // e and the encoder's count direction have opposite signs
  std::size_t samples = 0;        // rows in the fit
  std::size_t first_row = 0, last_row = 0;
  std::vector<std::string> warnings;
};

// A5's voltage from its 10-bit count: the middle of the count's step,
// (adc + 0.5) Vref / 1024 (the ATmega's ADC rounds down: code = floor(1024 V / Vref)).
double adc_count_to_V(double adc, double adc_reference_V);

// The divider's closed form (lead B on ground, lead A through R1 to A5, A5
// through R2 to V_bias, no current in the motor but the divider's own):
//   V_A5 = V_bias (R + R1) / (R + R1 + R2) + e R2 / (R + R1 + R2),
// R the motor's winding (R << R1: the docs drop it).
double divider_a5_V(double emf_V, double bias_V, double r1_ohm, double r2_ohm,
                    double motor_ohm = 0);

// Fits K from the rows while the wheel turns (plus half a second either side).
// Throws boram::Error for: rows and columns of different lengths, fewer than
// 20 rows, a gain outside (0, 1), a wheel that never moved, A5 at 0 or 1023
// (the emf outside the divider's range) while the wheel turns.
BackEmfFit fit_back_emf(const BackEmfData& data);

}  // namespace boram
