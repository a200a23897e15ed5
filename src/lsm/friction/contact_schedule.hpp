#pragma once
// The order in which the friction solve's Gauss-Seidel visits its contacts, chosen so that threads
// share a sweep with results independent of their number. Contacts are cut into tiles of
// consecutive contacts (a spatially sorted list makes a tile a patch of the packing); a contact
// is inner when each of its particles has contacts in its own tile only, so inner contacts of
// different tiles share no particle and the tiles run at once, each in contact order. The other
// contacts (the seams) follow by the boundary between consecutive tiles t and t + 1 that holds
// all their particles' contacts: boundaries 0, 2, 4, ... share no particle, nor do 1, 3, 5, ...,
// so each of the two phases runs its boundaries at once, each in contact order; seam contacts
// whose particles reach over more than two tiles come last, in order. One thread takes the same
// order, so any thread count gives the same bits.
#include <cstdint>
#include <vector>

#include "lsm/core/particles.hpp"

namespace lsm {

struct ContactSchedule {
  std::size_t n = 0;                      // contacts
  std::size_t tile = 1;                   // contacts per tile (a function of n alone)
  std::vector<std::uint8_t> seam;         // per contact: 1 when it is not inner to its tile
  std::vector<std::int32_t> seam_order;   // seam contacts group by group, in contact order
  // Group g holds seam_order[group_start[g] .. group_start[g + 1]); the groups of phase p are
  // phase_start[p] .. phase_start[p + 1] (even boundaries, odd boundaries, the rest in one).
  std::vector<std::int32_t> group_start;
  std::int32_t phase_start[4] = {0, 0, 0, 0};
  // Per tile: 1 when one of its contacts is a wall's (i = -1); the sweeps visit the others' pair
  // contacts without asking each contact (pair contacts come first, so most tiles have none).
  std::vector<std::uint8_t> tile_walls;
  std::uint64_t version = 0;  // new at each build that changed the order (unique in the process)

  std::size_t tiles() const { return n == 0 ? 0 : (n + tile - 1) / tile; }

  // From the contacts' ends (i = -1 for a wall) and the particle count; kept as it is when the
  // ends are those of the last build.
  void build(std::size_t count, const Index* i, const Index* j, std::size_t particles);

 private:
  std::vector<std::uint64_t> last_ends;
  std::vector<std::int32_t> lo, hi;  // per particle: the lowest and highest tile of its contacts
  std::vector<std::int32_t> group_of, per_group, slot;
  bool built = false;
};

// About this many tiles (whole sum blocks; one more when the contacts are not a multiple of
// theirs): about the threads a sweep can use.
inline constexpr std::size_t max_tiles = 16;

}  // namespace lsm
