#include "lsm/experiment/experiment.hpp"

#include <fmt/format.h>

#include "lsm/core/error.hpp"

namespace lsm {

std::unique_ptr<Experiment> make_experiment(const Config& c, const std::filesystem::path& out_dir,
                                            bool resumed) {
  // One line per experiment, each in its own file (waves.cpp, elastic.cpp, fracture.cpp, fault.cpp).
  if (c.experiment == "none") {
    struct None final : Experiment {
      bool samples_particles() const override { return false; }
    };
    return std::make_unique<None>();
  }
  if (c.experiment == "waves") return make_waves(c, out_dir, resumed);
  if (c.experiment == "elastic") return make_elastic(c, out_dir, resumed);
  if (c.experiment == "fracture") return make_fracture(c, out_dir, resumed);
  if (c.experiment == "stick-slip" || c.experiment == "gouge") return make_fault(c, out_dir, resumed);
  if (c.experiment == "dem-compare")  // dem/compare.cpp drives its own runs of the experiments above
    throw InputError("experiment.type = \"dem-compare\" runs only through `lsm run`");
  throw InputError(fmt::format("experiment.type: '{}' is not built yet", c.experiment));
}

}  // namespace lsm
