#pragma once
// Reading a scenario: TOML text + command-line overrides -> validated lsm::Config.
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "lsm/scenario/config.hpp"

namespace lsm {

// A scenario that cannot be run. what() is one line naming the key or file and what is wrong,
// e.g. "time.dt: must be > 0, got -0.1" or "scenario file 'x.toml' not found".
class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads and validates the scenario file at `path`, after applying `overrides` ("section.key=value",
// the value written as TOML; a bare word is accepted for string keys). Throws ScenarioError.
Config load_scenario(const std::string& path, const std::vector<std::string>& overrides = {});

// The same from text; `source_name` labels parse errors and gives the default name (its stem).
// A lattice's peak memory a particle while it is made (peak RSS of a 1000 x 1000 lattice, 381 B;
// its heap in use after is ~195): larger lattices than this machine holds are refused on input.
inline constexpr double lattice_peak_bytes = 380;

Config parse_scenario_string(std::string_view toml_text, const std::vector<std::string>& overrides = {},
                             std::string_view source_name = "scenario.toml");

}  // namespace lsm
