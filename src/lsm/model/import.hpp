#pragma once
// Imported packings: particles and bonds read from a CSV file or an ESyS-Particle geometry file
// (LSMGeometry 1.2), so that users can bring the specimens they already have. Every malformed
// line stops the read with InputError "FILE:LINE: what is wrong".
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace lsm {

struct ImportedPacking {
  std::vector<double> x, y, radius;
  std::vector<double> mass;                     // empty: the file gives none
  std::vector<double> vx, vy;                   // empty: at rest
  std::vector<std::uint32_t> tags;              // empty: none
  std::vector<std::pair<std::size_t, std::size_t>> bonds;  // row indices, first < second
  std::optional<std::array<double, 4>> bounding_box;       // xmin, ymin, xmax, ymax (ESyS header)
  std::array<bool, 2> periodic{false, false};              // ESyS PeriodicBoundaries x, y
};

// ESyS-Particle geometry: header (BoundingBox, PeriodicBoundaries, Dimension 2D), a particle block
// of `x y z radius id tag` lines (extra columns of other particle types ignored), and a
// BeginConnect block of `id1 id2 tag` lines naming particles by id.
ImportedPacking read_esys_geometry(const std::string& path);

// CSV: a header naming the columns (x, y, radius required; mass, vx, vy, tags, id optional), a
// particle per line, then optionally a line `bonds`, a header `i,j` and a bond per line (particle
// ids, or row numbers from 0 when there is no id column). Blank lines and lines starting with #
// are skipped.
ImportedPacking read_particle_csv(const std::string& path);

// By format: "esys" or "csv".
ImportedPacking read_packing_file(const std::string& path, const std::string& format);

}  // namespace lsm
