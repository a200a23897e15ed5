#pragma once
// summary.json's provenance: what made the figures (version, commit, build, threads, ranks,
// seed, the scenario as resolved), shared by a run and the dem-compare experiment's own summary.
#include <toml++/toml.h>

#include "lsm/scenario/config.hpp"

namespace lsm {

toml::table run_provenance(const Config& c, int threads, int ranks);

}  // namespace lsm
