// Mathematical and physical constants, defined once for the whole project.
#pragma once

namespace boram {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2 * kPi;

// The default of environment.gravity_m_s2 (docs/formats.md), m/s^2.
inline constexpr double kStandardGravity_m_s2 = 9.81;

}  // namespace boram
