// The [simulation] table of a parameter file (docs/simulation.md): the opt-in
// hardware effects and sensor constants of the simulated robot.
#pragma once

#include "core/plant.hpp"
#include "formats/params.hpp"

namespace boram {

// Every key is optional; a missing key keeps the default of
// core/plant.hpp (the ideal average motor). Throws boram::Error naming the
// file, line, key and value for a value the simulation cannot use.
SimulationParams simulation_params(const ParamSet& params);

}  // namespace boram
