#pragma once
// Counter-based random numbers from the scenario seed: a draw is a pure function of (seed, stream,
// key), so a bond's strength or a mode's phase does not depend on the order things are built in,
// on the thread count or on the standard library.
#include <cstdint>

namespace lsm {

// One stream per use of the seed, so that adding a use never shifts the numbers of another.
enum class RandomStream : std::uint64_t {
  fault_phase = 1,
  bond_strength = 2,
  packing_radius = 11,    // the random lattice's radii, keyed by draw number
  packing_position = 12,  // its initial positions, keyed by 2 k and 2 k + 1
  grain_size = 20,        // grain sizes, keyed by draw number
  grain_shape = 21,       // each grain's aspect, angle and roughness
  grain_order = 22,       // the seeds' tie-break key, by global id
};

inline std::uint64_t splitmix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Uniform in the open interval (0, 1), 53 bits.
inline double uniform_open(std::uint64_t seed, RandomStream stream, std::uint64_t key) {
  const std::uint64_t h =
      splitmix64(splitmix64(splitmix64(seed) ^ static_cast<std::uint64_t>(stream)) ^ key);
  return (static_cast<double>(h >> 11) + 0.5) * 0x1.0p-53;
}

}  // namespace lsm
