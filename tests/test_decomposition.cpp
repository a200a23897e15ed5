// The domain decomposition's geometry against hand-worked grids and brute force over random points:
// one owner per point, ghost destinations = every (sub-domain, periodic image) within the ghost
// width, and the ghost-band area formula against counted ghosts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <tuple>
#include <vector>

#include "lsm/core/error.hpp"
#include "lsm/parallel/decomposition.hpp"

namespace lsm::parallel {
namespace {

Box make_box(double lx, double ly, bool px, bool py) {
  Box b;
  b.lo = {-3, 2};  // off the origin, so an edge formula that forgets lo fails
  b.length = {lx, ly};
  b.periodic = {px, py};
  return b;
}

TEST(Decomposition, GridChoice) {
  // Perimeter of a sub-domain a + b, by hand. Square 100 x 100: 2 -> 50+100 either way (ties take
  // more columns), 4 -> 2x2 (100) beats 4x1 (125), 6 -> 3x2 (83.3) beats 6x1 (116.7).
  const Box square = make_box(100, 100, false, false);
  const std::map<int, std::pair<int, int>> want_square{{1, {1, 1}}, {2, {2, 1}}, {4, {2, 2}}, {6, {3, 2}}};
  for (auto [n, g] : want_square) {
    const auto s = choose_grid(n, square);
    EXPECT_EQ(std::make_pair(s.px, s.py), g) << n << " ranks, square";
  }
  // 4:1 box 400 x 100: 4 -> 4x1 (200) beats 2x2 (250), 6 -> 6x1 (166.7) beats 3x2 (183.3).
  const Box long_box = make_box(400, 100, true, false);
  const std::map<int, std::pair<int, int>> want_long{{1, {1, 1}}, {2, {2, 1}}, {4, {4, 1}}, {6, {6, 1}}};
  for (auto [n, g] : want_long) {
    const auto s = choose_grid(n, long_box);
    EXPECT_EQ(std::make_pair(s.px, s.py), g) << n << " ranks, 4:1";
  }
  // A 4:1 box stood up takes rows.
  EXPECT_EQ(choose_grid(4, make_box(100, 400, false, false)).py, 4);
  // Sub-domains narrower than the ghost width are skipped: 6 on 12 x 12 with width 3 can't be 6x1.
  const auto s = choose_grid(6, make_box(12, 12, false, false), 3.0);
  EXPECT_EQ(std::make_pair(s.px, s.py), std::make_pair(3, 2));
  EXPECT_THROW(choose_grid(4, make_box(4, 4, false, false), 3.0), InputError);
  EXPECT_THROW(Decomposition(make_box(4, 4, false, false), GridShape{2, 1}, 3.0), InputError);
}

TEST(Decomposition, EveryPointHasExactlyOneOwner) {
  std::mt19937_64 rng(3);
  for (bool periodic : {false, true}) {
    const Box box = make_box(12, 9, periodic, periodic);
    const Decomposition d(box, GridShape{3, 2}, 1.3);
    std::uniform_real_distribution<double> ux(-30, 30), uy(-25, 35);
    for (int k = 0; k < 20000; ++k) {
      // Far outside too: periodic points wrap, walled ones clamp to the edge sub-domain.
      double x = ux(rng), y = uy(rng);
      if (k % 10 == 0) x = box.lo[0] + box.length[0] * (k % 4);  // exactly on edges
      const int o = d.owner(x, y);
      ASSERT_GE(o, 0);
      ASSERT_LT(o, d.ranks());
      if (!periodic) {
        x = std::clamp(x, box.lo[0], box.lo[0] + box.length[0] * (1 - 1e-15));
        y = std::clamp(y, box.lo[1], box.lo[1] + box.length[1] * (1 - 1e-15));
      } else {
        x = box.wrap(0, x), y = box.wrap(1, y);
        if (x >= box.lo[0] + box.length[0]) x -= box.length[0];
        if (y >= box.lo[1] + box.length[1]) y -= box.length[1];
      }
      int holders = 0, holder = -1;
      for (int r = 0; r < d.ranks(); ++r) {
        const auto lo = d.lo(r), hi = d.hi(r);
        if (x >= lo[0] && x < hi[0] && y >= lo[1] && y < hi[1]) ++holders, holder = r;
      }
      ASSERT_EQ(holders, 1) << x << ", " << y;
      ASSERT_EQ(o, holder);
    }
  }
}

using Dest = std::tuple<int, int, int>;  // rank, shift x, shift y

// Every (sub-domain, image) within the width of a point of rank `owner`, over all sub-domains.
std::vector<Dest> brute_destinations(const Decomposition& d, int owner, double x, double y) {
  const Box& box = d.box();
  std::vector<Dest> out;
  for (int sx = -1; sx <= 1; ++sx)
    for (int sy = -1; sy <= 1; ++sy) {
      if ((sx && !box.periodic[0]) || (sy && !box.periodic[1])) continue;
      const double qx = x + sx * box.length[0], qy = y + sy * box.length[1];
      for (int r = 0; r < d.ranks(); ++r) {
        if (r == owner && sx == 0 && sy == 0) continue;
        const auto lo = d.lo(r), hi = d.hi(r);
        const double cx = std::clamp(qx, lo[0], hi[0]), cy = std::clamp(qy, lo[1], hi[1]);
        if ((qx - cx) * (qx - cx) + (qy - cy) * (qy - cy) < d.ghost_width() * d.ghost_width())
          out.emplace_back(r, sx, sy);
      }
    }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Decomposition, GhostBandsMatchBruteForce) {
  std::mt19937_64 rng(5);
  const std::vector<GridShape> grids{{1, 1}, {2, 1}, {1, 2}, {2, 2}, {3, 2}, {4, 3}};
  int cases = 0;
  long ghosts_total = 0;
  for (const auto g : grids)
    for (int periodic = 0; periodic < 4; ++periodic) {
      const Box box = make_box(12, 9, periodic & 1, periodic & 2);
      const Decomposition d(box, g, 1.3);
      // Neighbours are symmetric: r sends to s with shift t iff s sends to r with shift -t.
      for (int r = 0; r < d.ranks(); ++r)
        for (const auto& n : d.neighbours(r)) {
          const Neighbour back{r, {static_cast<std::int8_t>(-n.shift[0]), static_cast<std::int8_t>(-n.shift[1])}};
          const auto& ns = d.neighbours(n.rank);
          EXPECT_EQ(std::count(ns.begin(), ns.end(), back), 1);
          EXPECT_EQ(std::count(d.neighbours(r).begin(), d.neighbours(r).end(), n), 1);
        }
      std::uniform_real_distribution<double> ux(box.lo[0], box.lo[0] + 12), uy(box.lo[1], box.lo[1] + 9);
      std::vector<Neighbour> got;
      for (int k = 0; k < 3000; ++k) {
        const double x = ux(rng), y = uy(rng);
        const int o = d.owner(x, y);
        d.ghost_destinations(o, x, y, got);
        std::vector<Dest> mine;
        for (const auto& n : got) mine.emplace_back(n.rank, n.shift[0], n.shift[1]);
        std::sort(mine.begin(), mine.end());
        ASSERT_EQ(mine, brute_destinations(d, o, x, y))
            << g.px << "x" << g.py << " periodic " << periodic << " at " << x << ", " << y;
        ghosts_total += static_cast<long>(mine.size());
      }
      ++cases;
    }
  std::printf("[ figures ] %d grid/periodicity cases x 3000 points: %ld ghost copies, all as brute force\n",
              cases, ghosts_total);
}

TEST(Decomposition, CommVolumeCountsGhosts) {
  // Uniform points at density 25: the ghosts each rank receives against density x band area.
  std::mt19937_64 rng(9);
  const double density = 25, w = 1.3;
  for (bool periodic : {false, true}) {
    const Box box = make_box(30, 30, periodic, periodic);
    const Decomposition d(box, GridShape{3, 3}, w);
    std::uniform_real_distribution<double> ux(box.lo[0], box.lo[0] + 30), uy(box.lo[1], box.lo[1] + 30);
    std::vector<long> received(d.ranks(), 0);
    std::vector<Neighbour> got;
    const int n = static_cast<int>(density * 900);
    for (int k = 0; k < n; ++k) {
      const double x = ux(rng), y = uy(rng);
      d.ghost_destinations(d.owner(x, y), x, y, got);
      for (const auto& g : got) ++received[g.rank];
    }
    for (int r = 0; r < d.ranks(); ++r) {
      const auto v = d.comm_volume(r, density, 40);
      // Counts are binomial: within 5 standard deviations of the mean.
      EXPECT_NEAR(received[r], v.ghosts, 5 * std::sqrt(v.ghosts)) << "rank " << r << " periodic " << periodic;
      EXPECT_DOUBLE_EQ(v.bytes, 40 * v.ghosts);
    }
    // By hand, sub-domains 10 x 10: interior 2 w (a + b) + pi w^2; a walled corner w (a + b) + pi w^2 / 4.
    EXPECT_NEAR(d.comm_volume(4, 1, 0).band_area, 2 * w * 20 + M_PI * w * w, 1e-12);
    EXPECT_NEAR(d.comm_volume(0, 1, 0).band_area,
                periodic ? 2 * w * 20 + M_PI * w * w : w * 20 + M_PI * w * w / 4, 1e-12);
    std::printf("[ figures ] 3x3 %s, density %.0f, width %.1f: ghosts received by rank 0 %ld "
                "(band estimate %.1f), rank 4 %ld (%.1f)\n",
                periodic ? "periodic" : "walled", density, w, received[0],
                d.comm_volume(0, density, 40).ghosts, received[4], d.comm_volume(4, density, 40).ghosts);
  }
}

}  // namespace
}  // namespace lsm::parallel
