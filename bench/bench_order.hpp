#pragma once
// The benchmarks' --shuffle, --rows and --hilbert: the particles renumbered before the timing, at
// random (a scattered order, as an imported file's) and then in rows of cells or along the Hilbert
// curve (model/reorder.hpp), to time what the order costs.
#include <CLI/CLI.hpp>
#include <numeric>
#include <random>
#include <vector>

#include "lsm/model/reorder.hpp"
#include "lsm/stepper/simulation.hpp"

namespace lsm::bench {

struct OrderOptions {
  bool shuffle = false, rows = false, hilbert = false;
  void add_to(CLI::App& app) {
    app.add_option("--shuffle", shuffle, "renumber the particles at random before the timing (0|1)");
    app.add_option("--rows", rows, "then renumber them in rows of cells, neighbour.sort_order = \"rows\" (0|1)");
    app.add_option("--hilbert", hilbert, "then renumber them along the Hilbert curve (0|1)");
  }
  void apply(Simulation& sim) const {
    if (shuffle) {
      std::vector<Index> order(sim.model().particles.size());
      std::iota(order.begin(), order.end(), Index{0});
      std::mt19937_64 g(17);
      std::shuffle(order.begin(), order.end(), g);
      sim.renumber_particles(order);
    }
    if (rows || hilbert) {
      const Model& m = sim.model();
      sim.renumber_particles(spatial_order(m.particles, m.box, m.typical_spacing, hilbert ? SortOrder::hilbert : SortOrder::rows));
    }
  }
};

}  // namespace lsm::bench
