#include "lsm/friction/contact_schedule.hpp"

#include <algorithm>
#include <atomic>

#include "lsm/core/threads.hpp"

namespace lsm {

void ContactSchedule::build(std::size_t count, const Index* i, const Index* j, std::size_t particles) {
  auto ends = [&](std::size_t k) {
    return static_cast<std::uint64_t>(static_cast<std::uint32_t>(i[k])) << 32 |
           static_cast<std::uint32_t>(j[k]);
  };
  bool same = built && last_ends.size() == count;
  for (std::size_t k = 0; same && k < count; ++k) same = last_ends[k] == ends(k);
  if (same) return;
  n = count;
  tile = std::max(sum_block, (n / max_tiles + sum_block - 1) / sum_block * sum_block);
  const auto none = static_cast<std::int32_t>(tiles());
  lo.assign(particles, none);
  hi.assign(particles, -1);
  auto mark = [&](Index p, std::int32_t t) {
    const auto q = static_cast<std::size_t>(p);
    lo[q] = std::min(lo[q], t);
    hi[q] = std::max(hi[q], t);
  };
  tile_walls.assign(tiles(), 0);
  for (std::size_t k = 0; k < n; ++k) {
    const auto t = static_cast<std::int32_t>(k / tile);
    mark(j[k], t);
    if (i[k] != -1) mark(i[k], t);
    else tile_walls[static_cast<std::size_t>(t)] = 1;
  }
  // Groups: boundary b (its particles' contacts in tiles b and b + 1 only) is group b / 2 of
  // phase b % 2; the rest is the one group of phase 2.
  const std::int32_t bounds = std::max<std::int32_t>(none - 1, 0);
  const std::int32_t even = (bounds + 1) / 2, odd = bounds / 2;
  auto group = [&](std::int32_t b) { return b % 2 == 0 ? b / 2 : even + b / 2; };
  const std::int32_t rest = even + odd;
  seam.resize(n);
  group_of.assign(n, -1);
  per_group.assign(static_cast<std::size_t>(rest) + 1, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const auto t = static_cast<std::int32_t>(k / tile);
    const auto qj = static_cast<std::size_t>(j[k]);
    std::int32_t l = lo[qj], h = hi[qj];
    if (i[k] != -1) {
      const auto qi = static_cast<std::size_t>(i[k]);
      l = std::min(l, lo[qi]);
      h = std::max(h, hi[qi]);
    }
    seam[k] = l != t || h != t;
    if (!seam[k]) continue;
    const std::int32_t g = h - l == 1 ? group(l) : rest;
    group_of[k] = g;
    ++per_group[static_cast<std::size_t>(g)];
  }
  group_start.assign(static_cast<std::size_t>(rest) + 2, 0);
  for (std::int32_t g = 0; g <= rest; ++g) group_start[g + 1] = group_start[g] + per_group[g];
  phase_start[0] = 0;
  phase_start[1] = even;
  phase_start[2] = rest;
  phase_start[3] = rest + 1;
  slot.assign(group_start.begin(), group_start.end() - 1);
  seam_order.resize(static_cast<std::size_t>(group_start.back()));
  for (std::size_t k = 0; k < n; ++k)
    if (seam[k]) seam_order[static_cast<std::size_t>(slot[group_of[k]]++)] = static_cast<std::int32_t>(k);
  last_ends.resize(n);
  for (std::size_t k = 0; k < n; ++k) last_ends[k] = ends(k);
  built = true;
  static std::atomic<std::uint64_t> builds{0};
  version = ++builds;
}

}  // namespace lsm
