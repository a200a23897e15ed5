#pragma once
#include "lsm/model/model.hpp"
#include "lsm/scenario/config.hpp"

namespace lsm {
// Builds the model a scenario describes; throws InputError naming the key or particle at fault.
Model build_model(const Config& c);
}  // namespace lsm
