#pragma once
// The simulation box: its extent and which directions are periodic. Periodic pairs and bonds carry
// an integer image shift, so a kernel computes x_j - x_i + image * L without branches.
#include <array>
#include <cmath>
#include <cstdint>

namespace lsm {

struct Box {
  std::array<double, 2> lo{0, 0};
  std::array<double, 2> length{0, 0};
  std::array<bool, 2> periodic{false, false};

  // Image shift (in box lengths) that brings the separation d along axis a to the nearest image.
  std::int8_t nearest_image(int a, double d) const {
    if (!periodic[a]) return 0;
    return static_cast<std::int8_t>(-std::nearbyint(d / length[a]));
  }
  double wrap(int a, double p) const {
    if (!periodic[a]) return p;
    const double s = std::floor((p - lo[a]) / length[a]);
    return p - s * length[a];
  }
};

}  // namespace lsm
