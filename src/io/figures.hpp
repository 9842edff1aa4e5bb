// The figure of each command, built from exactly the result structs the
// command computed (no math here beyond placing things on axes). Each
// function returns a plot::Figure; plot::write_figure draws it.
#pragma once

#include <string>

#include "core/balance_model.hpp"
#include "io/plot.hpp"

namespace boram::figures {

// `boram gains`: the closed-loop poles (eigenvalues of Ad - Bd K) in the
// z-plane with the unit circle and the open-loop poles (eigenvalues of Ad),
// beside a close-up of the region the poles occupy. `sources` names the
// parameter files.
plot::Figure gains(const BalanceDesign& design, const std::string& sources);

}  // namespace boram::figures
